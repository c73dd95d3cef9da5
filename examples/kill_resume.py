"""Kill `lerobot-train` with SIGKILL again and again, resume it each time, and check the result is the uninterrupted run.

    python examples/kill_resume.py --work_dir outputs/kill_resume --kills 4 --seed 0 -- \\
        --policy.type=discrete ... --dataset.repo_id=... --steps=8 --save_freq=1 --log_freq=1

Everything after `--` is passed to `lerobot-train` (not `--output_dir`/`--resume`: the script sets them; use
`--log_freq=1` so it can see which steps ran). It first trains `<work_dir>/reference` without interruption, then
runs `<work_dir>/killed`, killing it at seeded random points: while a checkpoint is being written (the moment its
`checkpoints/<step>/` folder appears, before `last` points at it) and between checkpoints (during a training step,
in stage 1, right after the stage switch and in stage 2). After every kill it checks that `checkpoints/last`, if
present, is a complete checkpoint; re-points it with `repair_last_checkpoint` if LeRobot was killed between
removing and re-creating the link; and resumes with `--resume=true`, checking that the resumed run starts right
after the last checkpoint. At the end the killed run's final weights must equal the reference's bit for bit.
Exit status 0 means all of that held.

Keep the run inside its first epoch (steps x batch_size < frames): LeRobot 0.6.1 restores the sampler's epoch before
`accelerator.prepare`, whose loader then resets it to 0, so a resume in a later epoch replays epoch 0's data order
(huggingface/lerobot PR #4692, open) and the weights cannot match. The script warns when the run is longer.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from safetensors.torch import load_file

from lerobot_discrete_policy.checkpoints import is_complete_checkpoint, repair_last_checkpoint

LEROBOT_TRAIN = str(Path(sys.executable).parent / "lerobot-train")


def _arg(args: list[str], name: str) -> str:
    for a in args:
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    raise SystemExit(f"pass --{name}=... to lerobot-train after `--`")


def _last_step(run: Path) -> int | None:
    try:  # LeRobot may be swapping the link right now
        target = os.readlink(run / "checkpoints" / "last")
    except OSError:
        return None
    return int(Path(target).name) if Path(target).name.isdigit() else None


def _logged_steps(log: str) -> list[int]:
    return [int(s) for s in re.findall(r"\bstep:(\d+) ", log)]


def _start(run: Path, train_args: list[str], log_file: Path) -> subprocess.Popen:
    last = run / "checkpoints" / "last"
    if last.exists():
        cmd = [LEROBOT_TRAIN, "--resume=true", f"--config_path={last / 'pretrained_model' / 'train_config.json'}"]
    else:
        shutil.rmtree(run, ignore_errors=True)  # killed before its first checkpoint: nothing to keep
        cmd = [LEROBOT_TRAIN, *train_args, f"--output_dir={run}"]
    return subprocess.Popen(cmd, stdout=log_file.open("w"), stderr=subprocess.STDOUT)


def _wait_and_kill(proc: subprocess.Popen, run: Path, step: int, mode: str, rng: random.Random) -> bool:
    """Kills `proc` at the planned point; False if it finished first."""
    target = run / "checkpoints" / f"{step:06d}"
    while proc.poll() is None:
        if mode == "writing_checkpoint" and target.exists():
            break
        if mode == "between_checkpoints" and _last_step(run) == step:
            time.sleep(rng.uniform(0.0, 0.3))
            break
        time.sleep(0.001)
    if proc.poll() is not None:
        return False
    proc.kill()
    proc.wait()
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work_dir", type=Path, required=True)
    parser.add_argument("--kills", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("train_args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    train_args = [a for a in args.train_args if a != "--"]
    steps, save_freq = int(_arg(train_args, "steps")), int(_arg(train_args, "save_freq"))
    vqvae_steps = int(_arg(train_args, "policy.vqvae_steps"))
    info = Path(_arg(train_args, "dataset.root")) / "meta" / "info.json"
    frames = json.loads(info.read_text())["total_frames"] if info.is_file() else None
    if frames is not None and steps * int(_arg(train_args, "batch_size")) > frames:
        print(f"WARNING: {steps} steps x batch_size go past the first epoch of {frames} frames; LeRobot 0.6.1 does "
              "not resume later epochs sample-exactly (lerobot PR #4692), so the final weights will differ.")
    shutil.rmtree(args.work_dir, ignore_errors=True)
    args.work_dir.mkdir(parents=True)

    reference = args.work_dir / "reference"
    ref_log = args.work_dir / "reference.log"
    if subprocess.run([LEROBOT_TRAIN, *train_args, f"--output_dir={reference}"], stdout=ref_log.open("w"),
                      stderr=subprocess.STDOUT).returncode != 0:
        raise SystemExit(f"the uninterrupted run failed; see {ref_log}")

    # Kill points (checkpoint step, how), seeded: mid-write in stage 1, right after the stage-switch checkpoint,
    # then any kind in stage 2 — spread out so that each is still ahead of the run when its segment starts.
    rng = random.Random(args.seed)
    saved = list(range(save_freq, steps, save_freq))
    switch = max([s for s in saved if s <= vqvae_steps] or saved[:1])
    stage_1 = [s for s in saved if s < switch] or [switch]
    stage_2 = [s for s in saved if s > switch + save_freq] or [saved[-1]]
    plan = [(rng.choice(stage_1), "writing_checkpoint"), (switch, "between_checkpoints")]
    while len(plan) < args.kills:
        plan.append((rng.choice(stage_2), rng.choice(["between_checkpoints", "writing_checkpoint"])))
    plan = sorted(plan[: args.kills])

    run = args.work_dir / "killed"
    segment = kills = 0
    for planned, mode in plan + [(steps, "finish")]:
        resumed_from = _last_step(run) or 0
        # a point the run has not passed yet, and for a mid-write kill a checkpoint folder not yet started
        step = max(planned, resumed_from + 1)
        while mode == "writing_checkpoint" and (run / "checkpoints" / f"{step:06d}").exists():
            step += save_freq
        if mode != "finish" and step >= steps:
            continue
        log_file = args.work_dir / f"killed_{segment}.log"
        proc = _start(run, train_args, log_file)
        if mode == "finish":
            if proc.wait() != 0:
                raise SystemExit(f"the final resumed run failed; see {log_file}")
        elif not _wait_and_kill(proc, run, step, mode, rng):
            raise SystemExit(f"the run ended before the planned kill ({mode} at {step}); see {log_file}")
        else:
            kills += 1
        ran = _logged_steps(log_file.read_text())
        if ran and ran[0] != resumed_from + 1:
            raise SystemExit(f"segment {segment} resumed from checkpoint {resumed_from} but ran step {ran[0]} first")
        last = run / "checkpoints" / "last"
        complete = last.exists() and is_complete_checkpoint(last)
        if last.exists() and not complete:
            raise SystemExit(f"after a kill, {last} points at an incomplete checkpoint")
        repaired = ""
        if not complete and (run / "checkpoints").exists():
            newest = repair_last_checkpoint(run)
            repaired = f"; last re-pointed at {newest.name}" if newest else "; no complete checkpoint: starts anew"
        if mode == "finish":
            where = "completed"
        elif mode == "writing_checkpoint":
            where = f"killed while writing checkpoint {step} (stage {1 if step <= vqvae_steps else 2})"
        else:
            where = f"killed after checkpoint {step}, in step {step + 1} (stage {1 if step < vqvae_steps else 2})"
        print(f"segment {segment}: resumed from {resumed_from}, ran steps {ran[:1]}..{ran[-1:]}, {where}; "
              f"last -> {_last_step(run)}{repaired}", flush=True)
        segment += 1

    final = f"checkpoints/{steps:06d}/pretrained_model/model.safetensors"
    a, b = load_file(reference / final), load_file(run / final)
    differ = sorted(k for k in a if k not in b or not (a[k] == b[k]).all())
    if differ or set(a) != set(b):
        raise SystemExit(f"final weights differ from the uninterrupted run in {differ or sorted(set(a) ^ set(b))}")
    print(f"OK: {kills} kills, final weights equal the uninterrupted run's ({len(a)} tensors)")


if __name__ == "__main__":
    main()
