"""End-to-end: the real `lerobot-train` and `lerobot-eval` CLIs on tiny local data, offline."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from safetensors.torch import load_file

from conftest import build_synthetic_dataset, tiny_cli_flags

FAKE_HUB = Path(__file__).parent / "fake_hub"
CAMERAS = ["observation.images.left", "observation.images.right"]


def run(cmd: list[str], env_extra: dict | None = None, timeout: int = 900, refused: bool = False) -> str:
    """`cmd`'s output; it must exit 0, or with `refused` exit non-zero."""
    # The CLIs installed next to this interpreter, whether or not its environment is activated.
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "PATH": path, **(env_extra or {})}
    # Its own session, so that on a timeout the whole group goes (torchrun's ranks run in sessions of their own, so
    # one that outlives its launcher is not in that group: the wait for the output after the kill is bounded).
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        try:
            out, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # a torchrun rank runs in a session of its own and still holds the pipe
            out = "(no output: a process outside the killed group still holds its output pipe)"
        pytest.fail(f"{' '.join(cmd)} still running after {timeout} s, killed:\n{out[-6000:]}")
    if refused:
        assert proc.returncode != 0, f"{' '.join(cmd)} was expected to be refused:\n{out[-6000:]}"
    else:
        assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{out[-6000:]}"
    return out


def step_losses(log: str) -> dict[int, str]:
    return {int(s): loss for s, loss in re.findall(r"step:(\d+) .*? loss:([0-9.]+)", log)}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return build_synthetic_dataset(tmp_path_factory.mktemp("data") / "ds", CAMERAS, n_episodes=4)


# `accelerate launch` with two processes; `--multi_gpu` selects its torchrun launcher, which on a machine without
# GPUs runs the ranks on CPU with gloo (lerobot-train passes cpu=True for --policy.device=cpu).
TWO_PROCESSES = ["accelerate", "launch", "--multi_gpu", "--num_processes=2", "--num_machines=1",
                 "--mixed_precision=no", "--dynamo_backend=no", str(Path(sys.executable).parent / "lerobot-train")]


def train(out: Path, dataset: Path, text_encoder: str, steps: int, vqvae_steps: int, extra=(),
          repo_id: str = "local/synthetic", launcher=("lerobot-train",)) -> str:
    return run(
        [*launcher, *tiny_cli_flags(text_encoder, vqvae_steps),
         f"--dataset.repo_id={repo_id}", f"--dataset.root={dataset}", f"--steps={steps}", "--batch_size=4",
         "--save_freq=2", "--log_freq=1", f"--output_dir={out}", "--num_workers=0", "--wandb.enable=false",
         "--seed=3", *extra]
    )


def test_a_run_whose_stage_2_never_starts_is_refused_before_training(tmp_path, dataset, text_encoder_path):
    out = run(["lerobot-train", *tiny_cli_flags(text_encoder_path, 4),
               "--dataset.repo_id=local/synthetic", f"--dataset.root={dataset}", "--steps=4", "--batch_size=4",
               f"--output_dir={tmp_path / 'train'}", "--num_workers=0", "--wandb.enable=false"], refused=True)
    assert "vqvae_steps=4 (stage 2 starts at step 4) and --steps=4: the latent diffusion model would never" in out
    assert "step:" not in out and not (tmp_path / "train" / "checkpoints").exists()


def test_train_both_stages_then_resume_matches_uninterrupted_run(tmp_path, dataset, text_encoder_path):
    # With the stage-2 EMA and the decoder's stage-2 copy on, which must resume too.
    ref_log = train(tmp_path / "ref", dataset, text_encoder_path, steps=6, vqvae_steps=3,
                    extra=["--policy.denoiser_ema=true", "--policy.finetune_decoder_on_samples=true"])
    ref = step_losses(ref_log)
    assert sorted(ref) == [1, 2, 3, 4, 5, 6]
    assert re.search(r"step:3 .*stage:1\.000", ref_log) and re.search(r"step:4 .*stage:2\.000", ref_log)
    for key in ("l1_loss", "codebook_loss", "commitment_loss", "codebook_perplexity", "codes_in_use",
                "diffusion_loss", "sampled_codes_l1"):
        assert f"{key}:" in ref_log
    final_ref = load_file(tmp_path / "ref/checkpoints/000006/pretrained_model/model.safetensors")
    assert int(final_ref["denoiser_ema.n_averaged"]) == 3
    assert any(k.startswith("denoiser_ema.module.latent_diffusion.") for k in final_ref)
    assert any(k.startswith("denoiser_ema.module.finetuned_decoder.") for k in final_ref)

    # A run killed after the step-2 checkpoint (stage 1) and one killed after step 4 (stage 2) resume exactly.
    for killed_after in ("000002", "000004"):
        run_dir = tmp_path / f"killed_{killed_after}"
        shutil.copytree(tmp_path / "ref", run_dir, symlinks=True)
        for ckpt in (run_dir / "checkpoints").iterdir():
            if ckpt.name not in ("last", killed_after):
                shutil.rmtree(ckpt)
        (run_dir / "checkpoints/last").unlink()
        (run_dir / "checkpoints/last").symlink_to(killed_after)
        cfg_path = run_dir / "checkpoints/last/pretrained_model/train_config.json"
        cfg = json.loads(cfg_path.read_text())
        cfg["output_dir"] = str(run_dir)
        cfg_path.write_text(json.dumps(cfg))
        log = run(["lerobot-train", "--resume=true", f"--config_path={cfg_path}"])
        resumed = step_losses(log)
        start = int(killed_after) + 1
        assert sorted(resumed) == list(range(start, 7))
        assert {s: ref[s] for s in resumed} == resumed
        final = load_file(run_dir / "checkpoints/000006/pretrained_model/model.safetensors")
        assert all((final[k] == final_ref[k]).all() for k in final_ref)


def test_stages_as_two_runs(tmp_path, dataset, text_encoder_path):
    train(tmp_path / "s1", dataset, text_encoder_path, steps=2, vqvae_steps=2, extra=["--policy.training_stage=vqvae"])
    s1 = tmp_path / "s1/checkpoints/last/pretrained_model"
    log = run(
        ["lerobot-train", f"--policy.path={s1}", "--policy.training_stage=diffusion", "--policy.push_to_hub=false",
         "--dataset.repo_id=local/synthetic", f"--dataset.root={dataset}", "--steps=2", "--batch_size=4",
         "--log_freq=1", f"--output_dir={tmp_path / 's2'}", "--num_workers=0", "--wandb.enable=false"]
    )
    assert re.search(r"step:1 .*diffusion_loss", log) and "l1_loss" not in log
    w1 = load_file(s1 / "model.safetensors")
    w2 = load_file(tmp_path / "s2/checkpoints/last/pretrained_model/model.safetensors")
    vq_keys = [k for k in w1 if k.startswith(("vqvae.", "observation_encoder."))]
    assert vq_keys and all((w1[k] == w2[k]).all() for k in vq_keys)
    assert any(not (w1[k] == w2[k]).all() for k in w1 if k.startswith("latent_diffusion.denoiser."))


def test_hub_push_then_lerobot_eval_on_metaworld(tmp_path, text_encoder_path):
    """Train on MetaWorld expert data, push through LeRobot's real Hub code path into a local HF cache, then
    `lerobot-eval --policy.path=<user>/<repo>` offline for one MetaWorld episode."""
    from lerobot_discrete_policy.metaworld_demos import generate

    data = tmp_path / "mw"
    rates = generate(["reach-v3", "button-press-topdown-v3"], 2, data, image_size=32, environment_state=False)
    assert set(rates) == {"reach-v3", "button-press-topdown-v3"}
    hub = tmp_path / "hub"
    hub_env = {"FAKE_HUB_CACHE": str(hub), "PYTHONPATH": f"{FAKE_HUB}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    flags = [f for f in tiny_cli_flags(text_encoder_path, 2) if not f.startswith("--policy.push_to_hub")]
    run(["lerobot-train", *flags, "--policy.push_to_hub=true", "--policy.repo_id=tester/discrete-tiny",
         "--dataset.repo_id=local/metaworld", f"--dataset.root={data}", "--steps=3", "--batch_size=4",
         f"--output_dir={tmp_path / 'train'}", "--num_workers=0", "--wandb.enable=false"], env_extra=hub_env)
    snapshot = next((hub / "models--tester--discrete-tiny/snapshots").iterdir())
    uploaded = sorted(p.name for p in snapshot.iterdir())
    for name in ("config.json", "model.safetensors", "train_config.json", "policy_preprocessor.json",
                 "policy_postprocessor.json", "README.md"):
        assert name in uploaded
    shutil.rmtree(tmp_path / "train")  # the eval must not find the local run

    out = tmp_path / "eval"
    run(["lerobot-eval", "--policy.path=tester/discrete-tiny", "--env.type=metaworld", "--env.task=reach-v3",
         "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}"], env_extra={"HF_HUB_CACHE": str(hub)})
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1 and "pc_success" in info["overall"]


def test_two_processes_train_both_stages_then_lerobot_eval_on_the_plugin_env(tmp_path, text_encoder_path):
    """`accelerate launch --num_processes 2 lerobot-train` on the two-camera MetaWorld layout runs both stages; its
    checkpoint loads and runs under `lerobot-eval --env.type=metaworld_cameras` (async vector envs)."""
    from lerobot_discrete_policy.metaworld_demos import generate

    data = tmp_path / "mw"
    generate(["reach-v3", "drawer-close-v3"], 2, data, image_size=32, layout="cameras", cameras=["corner2", "corner3"])
    log = train(tmp_path / "train", data, text_encoder_path, steps=4, vqvae_steps=2, repo_id="local/metaworld",
                launcher=TWO_PROCESSES)
    assert "Effective batch size: 4 x 2 = 8" in log
    assert re.search(r"step:2 .*stage:1\.000", log) and re.search(r"step:3 .*stage:2\.000", log)
    out = tmp_path / "eval"
    run(["lerobot-eval", f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
         "--env.type=metaworld_cameras", "--env.task=reach-v3,drawer-close-v3", "--env.cameras=[corner2,corner3]",
         "--env.image_size=32", "--env.episode_length=10", "--eval.n_episodes=2", "--eval.batch_size=2",
         "--eval.use_async_envs=true", f"--output_dir={out}"])
    info = json.loads((out / "eval_info.json").read_text())
    assert set(info["per_group"]) == {"reach-v3", "drawer-close-v3"}
    assert info["overall"]["n_episodes"] == 4


def test_state_only_train_then_lerobot_eval_without_cameras(tmp_path, text_encoder_path):
    """Tier S of the benchmarks: state + environment state + instruction, no images, through both CLIs."""
    from lerobot_discrete_policy.metaworld_demos import generate

    data = tmp_path / "mw"
    generate(["reach-v3", "drawer-close-v3"], 2, data, layout="state")
    train(tmp_path / "train", data, text_encoder_path, steps=3, vqvae_steps=2, repo_id="local/metaworld")
    out = tmp_path / "eval"
    run(["lerobot-eval", f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
         "--env.type=metaworld_cameras", "--env.task=reach-v3,drawer-close-v3", "--env.cameras=[]",
         "--env.episode_length=10", "--eval.n_episodes=2", "--eval.batch_size=2", "--eval.use_async_envs=false",
         f"--output_dir={out}"])
    info = json.loads((out / "eval_info.json").read_text())
    assert set(info["per_group"]) == {"reach-v3", "drawer-close-v3"} and info["overall"]["n_episodes"] == 4
    # The same evaluation under LeRobot's mixed precision (bf16 autocast on CPU), through the inference-settings
    # harness of BENCHMARKS.md reading a success-harness row of this run.
    bench = tmp_path / "bench"
    run_dir = bench / "reach-v3+drawer-close-v3" / "discrete" / "3steps" / "seed1"
    run_dir.mkdir(parents=True)
    eval_cmd = shlex.join(cmd := [
        "lerobot-eval", f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
        "--env.type=metaworld_cameras", "--env.task=reach-v3,drawer-close-v3", "--env.cameras=[]",
        "--env.episode_length=10", "--eval.n_episodes=2", "--eval.batch_size=2", "--eval.use_async_envs=false",
        f"--output_dir={run_dir / 'eval'}"])
    row = {"tier": "S", "tasks": "reach-v3,drawer-close-v3", "steps": 3, "policy": "discrete", "seed": 1,
           "mean_success": 0.0, "eval_cmd": eval_cmd}
    (bench / "results.jsonl").write_text(json.dumps(row) + "\n")
    settings = tmp_path / "settings.jsonl"
    script = str(Path(__file__).resolve().parents[1] / "examples" / "benchmark_inference.py")
    run([sys.executable, script, f"--results={bench / 'results.jsonl'}", "--policy=discrete",
         "--tasks=reach-v3,drawer-close-v3", "--steps=3", "--setting=amp=--policy.use_amp=true", f"--out={settings}"])
    measured = json.loads(settings.read_text())
    assert measured["setting"] == "amp" and set(measured["per_task_success"]) == {"reach-v3", "drawer-close-v3"}
    assert measured["runs_seen"] >= 1  # its own lerobot-eval, seen live while it ran
    assert measured["eval_cmd"] == shlex.join([*cmd[:-1], f"--output_dir={run_dir / 'eval_amp'}",
                                               "--policy.use_amp=true"])
    assert json.loads((run_dir / "eval_amp" / "eval_info.json").read_text())["overall"]["n_episodes"] == 4
    # The row trained on plain demonstrations: asking for DART ones names what was looked for.
    out = run([sys.executable, script, f"--results={bench / 'results.jsonl'}", "--policy=discrete",
               "--tasks=reach-v3,drawer-close-v3", "--steps=3", "--expert_noise=0.2", "--setting=amp=",
               f"--out={settings}"], refused=True)
    assert "3 steps, DART demos (expert noise 0.2)." in out
    # The same checkpoint and dataset through the per-task error diagnostic of BENCHMARKS.md.
    script = str(Path(__file__).resolve().parents[1] / "examples" / "error_per_task.py")
    errors = tmp_path / "errors.jsonl"
    common = [sys.executable, script, f"--policy_path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
              f"--dataset_root={data}", "--tasks=reach-v3,drawer-close-v3", "--every=3"]
    run([*common, "--episodes=2", f"--out={errors}"])
    measured = json.loads(errors.read_text())
    per_task = measured["per_task"]
    assert set(per_task) == {"reach-v3", "drawer-close-v3"}
    assert measured["action_names"] == ["x", "y", "z", "gripper"]  # as metaworld_demos names them
    assert measured["checkpoint_written"] <= measured["date"]  # the weights' mtime, in the rows' date format
    for m in per_task.values():
        assert m["frames"] > 0 and 0 <= m["code_agreement"] <= 1 and len(m["recon_l1_per_dim"]) == 4
        assert len(m["demo_step_change_per_dim"]) == 4 and max(m["demo_step_change_per_dim"]) > 0
        assert 0 < m["recon_l1"] and 0 < m["policy_l1"]
        assert 0 < m["recon_l1_other_frame"] and 0 < m["recon_l1_other_codes"]
    with pytest.raises(AssertionError, match="4 episodes, not 2 tasks x 3"):
        run([*common, "--episodes=3"])


def test_aloha_lerobot_layout_trains_then_runs_under_stock_lerobot_eval_aloha(tmp_path, text_encoder_path):
    """A bimanual checkpoint trained on the `lerobot` layout of `aloha_demos` (top camera stored downsampled,
    gym-aloha's task name as the instruction) runs under LeRobot's own `--env.type=aloha` (480x640 frames, resized
    by the policy), and a four-camera one under the plugin's `aloha_cameras`."""
    from lerobot_discrete_policy.aloha_demos import generate

    data = tmp_path / "aloha"
    generate(["transfer_cube"], 1, data, layout="lerobot", height=24, width=32)
    train(tmp_path / "train", data, text_encoder_path, steps=3, vqvae_steps=2, repo_id="local/aloha")
    out = tmp_path / "eval"
    run(["lerobot-eval", f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
         "--env.type=aloha", "--env.task=AlohaTransferCube-v0", "--env.episode_length=4", "--eval.n_episodes=1",
         "--eval.batch_size=1", f"--output_dir={out}"])
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1 and "pc_success" in info["overall"]

    data4 = tmp_path / "aloha4"
    generate(["transfer_cube"], 1, data4, height=12, width=16)
    train(tmp_path / "train4", data4, text_encoder_path, steps=3, vqvae_steps=2, repo_id="local/aloha")
    out4 = tmp_path / "eval4"
    run(["lerobot-eval", f"--policy.path={tmp_path / 'train4/checkpoints/last/pretrained_model'}",
         "--env.type=aloha_cameras", "--env.task=transfer_cube,insertion", "--env.observation_height=12",
         "--env.observation_width=16", "--env.episode_length=4", "--eval.n_episodes=1", "--eval.batch_size=1",
         f"--output_dir={out4}"])
    info4 = json.loads((out4 / "eval_info.json").read_text())
    assert info4["overall"]["n_episodes"] == 2


def test_franka_kitchen_droid_layout_trains_then_runs_under_lerobot_eval(tmp_path, text_encoder_path):
    """Two external cameras, 9-D joint state, 7-D end-effector actions: trained by stock lerobot-train, evaluated by
    stock lerobot-eval on the plugin's franka_kitchen env, one episode per sub-task."""
    from lerobot_discrete_policy.kitchen_demos import generate

    data = tmp_path / "kitchen"
    generate(["slide cabinet", "light switch"], 1, data, image_size=16)
    train(tmp_path / "train", data, text_encoder_path, steps=3, vqvae_steps=2, repo_id="local/franka_kitchen")
    out = tmp_path / "eval"
    run(["lerobot-eval", f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
         "--env.type=franka_kitchen", "--env.task=slide cabinet,light switch", "--env.image_size=16",
         "--env.episode_length=4", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}"])
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
