"""Success of trained checkpoints under other inference settings (BENCHMARKS.md "Inference settings").

Training does not depend on how a chunk is sampled, so settings such as the number of DDIM steps
(`--policy.num_inference_steps`), LeRobot's mixed precision (`--policy.use_amp=true`: bf16 autocast on CPU) or how
many actions of a chunk run before re-planning (`--policy.n_action_steps`) are measured on the checkpoints the
success harness already trained: each row of `<harness out>/results.jsonl` that matches `--policy/--tasks/--steps`
is evaluated again with its own recorded `lerobot-eval` command (same env seeds) plus the setting's flags, into its
own folder beside the row's `eval/`. One JSON line per (row, setting) is appended to `--out`; a pair already there
is skipped, so the command can be re-run after an interruption.

    python examples/benchmark_inference.py --results outputs/bench/tier_s/results.jsonl --policy discrete:x0_s1half \
        --tasks mt10 --steps 4000 --setting 'ddim5=--policy.num_inference_steps=5' \
        --setting 'amp=--policy.use_amp=true' --out examples/results/inference_settings.jsonl

The speed of each setting is the speed table's (examples/benchmark_speed.py); this measures what it costs in success.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
from pathlib import Path

from benchmark_success import per_task_success, row_run_folder, run_env, run_logged
from provenance import REPO, machine, repo_commit, utc_stamp
from run_layout import Demos, demos_fields, demos_label, row_demos


def setting_eval_cmd(eval_cmd: str, name: str, flags: list[str]) -> tuple[list[str], Path]:
    """The row's recorded lerobot-eval command with `flags` added and its output folder `eval` -> `eval_<name>`;
    and that folder."""
    cmd = shlex.split(eval_cmd)
    out = [i for i, a in enumerate(cmd) if a.startswith("--output_dir=")]
    if len(out) != 1 or not cmd[out[0]].endswith("/eval"):
        raise ValueError(f"Expected one --output_dir=<run>/eval in the row's eval command, got: {eval_cmd}")
    cmd[out[0]] = f"{cmd[out[0]]}_{name}"
    return cmd + flags, Path(cmd[out[0]].partition("=")[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, required=True, help="the success harness's results.jsonl")
    parser.add_argument("--policy", required=True, help="the rows' policy name, e.g. discrete:x0_s1half")
    parser.add_argument("--tasks", required=True, help="the rows' task set, as recorded (e.g. mt10)")
    parser.add_argument("--steps", type=int, required=True, help="the rows' training budget")
    parser.add_argument("--seeds", default=None, help="comma list; default: every matching row")
    parser.add_argument("--expert_noise", type=float, default=0.0,
                        help="the rows' demonstrations: 0 = plain, else the DART rows of benchmark_success "
                             "--expert_noise")
    parser.add_argument("--post_success_steps", type=int, default=0,
                        help="the rows' demonstrations: 0 = stopped at the first success, else the rows of "
                             "benchmark_success --post_success_steps")
    parser.add_argument("--setting", action="append", required=True,
                        help="NAME=FLAGS: lerobot-eval flags of one inference setting, e.g. "
                             "'ddim5=--policy.num_inference_steps=5'")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per evaluation")
    parser.add_argument("--out", type=Path, required=True, help="JSON lines, one per (row, setting), appended")
    args = parser.parse_args()
    demos = Demos(args.expert_noise, args.post_success_steps)

    rows = [r for r in map(json.loads, args.results.read_text().splitlines())
            if r["policy"] == args.policy and r["tasks"] == args.tasks and r["steps"] == args.steps
            and row_demos(r) == demos
            and (args.seeds is None or r["seed"] in {int(s) for s in args.seeds.split(",")})]
    if not rows:
        raise SystemExit(f"No row of {args.results} has policy {args.policy}, tasks {args.tasks}, {args.steps} steps, "
                         f"{demos_label(demos)}" + (f", seeds {args.seeds}" if args.seeds else "") + ".")
    done = set()
    if args.out.exists():
        done = {(r["policy"], r["tasks"], r["steps"], r["seed"], r["setting"], row_demos(r)) for r in
                map(json.loads, args.out.read_text().splitlines())}
    env = run_env(args.threads)
    commit = repo_commit()
    for row in sorted(rows, key=lambda r: r["seed"]):
        run_dir = row_run_folder(args.results.parent, row)
        if run_dir is None:
            print(f"seed {row['seed']}: its run folder is gone, skipped", flush=True)
            continue
        for setting in args.setting:
            name, _, flags = setting.partition("=")
            if (row["policy"], row["tasks"], row["steps"], row["seed"], name, demos) in done:
                continue
            cmd, eval_dir = setting_eval_cmd(row["eval_cmd"], name, shlex.split(flags))
            if eval_dir.exists():  # an interrupted evaluation: lerobot-eval would refuse the folder
                shutil.rmtree(eval_dir)
            eval_s, runs_seen = run_logged(cmd, run_dir / f"eval_{name}.log", env)
            per_task = per_task_success(json.loads((eval_dir / "eval_info.json").read_text()), row["tasks"])
            line = {
                "tier": row["tier"], "tasks": row["tasks"], "steps": row["steps"], "policy": row["policy"],
                "seed": row["seed"], **demos_fields(demos),
                "setting": name, "flags": flags, "per_task_success": per_task,
                "mean_success": sum(per_task.values()) / len(per_task), "recorded_mean_success": row["mean_success"],
                "eval_s": round(eval_s, 1), "threads": args.threads, "runs_seen": runs_seen,
                "eval_cmd": shlex.join(cmd),
                "date": utc_stamp(),
                "machine": machine(),
                "commit": commit, "load_avg_15min": round(os.getloadavg()[2], 2),
            }
            with args.out.open("a") as f:
                f.write(json.dumps(line) + "\n")
            print(f"{row['policy']} seed {row['seed']} {name}: {line['mean_success']:.1f} % "
                  f"(recorded {row['mean_success']:.1f} %, eval {eval_s:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
