"""The success harness gives every peer the same observations: Tier V adds each one's image input at one size."""

import argparse
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import benchmark_success  # noqa: E402
from benchmark_success import policy_flags  # noqa: E402
from run_layout import Demos, row_demos  # noqa: E402


def test_tier_v_flags_give_every_peer_the_images_at_one_size():
    discrete = policy_flags("discrete", 300, Path("clip"), "V", 48)
    assert "--policy.resize_images_to=[48,48]" in discrete and "--policy.vqvae_steps=100" in discrete
    diffusion = policy_flags("diffusion", 300, Path("clip"), "V", 48)
    assert "--policy.crop_shape=[42,42]" in diffusion and "--policy.pretrained_backbone_weights=null" in diffusion
    assert "--policy.pretrained_backbone_weights=null" in policy_flags("act", 300, Path("clip"), "V", 48)
    assert not any("crop_shape" in f for f in policy_flags("diffusion", 300, Path("clip")))  # Tier S: no images
    dit = policy_flags("multi_task_dit", 300, Path("clip"), "V", 48)
    assert "--policy.image_crop_shape=[42,42]" in dit and not any("pretrained_backbone" in f for f in dit)
    assert not any("image_crop_shape" in f for f in policy_flags("multi_task_dit", 300, Path("clip")))
    # Tier S multi_task_dit reads the 39-D observation as its state; on Tier V it gets the 4-D state like the others.
    assert benchmark_success.full_state("multi_task_dit", "S") and not benchmark_success.full_state("multi_task_dit", "V")


def test_tier_v_clip_takes_the_cropped_camera_image_in_7x7_patches(tmp_path):
    import torch
    from transformers import CLIPVisionModel

    clip = benchmark_success.clip_model(tmp_path, "V", 48)
    assert "clip" in clip.name and clip == tmp_path / "random-clip-small-42px"
    vision = CLIPVisionModel.from_pretrained(clip)
    out = vision(pixel_values=torch.rand(2, 3, 42, 42)).last_hidden_state
    assert out.shape == (2, 1 + 7 * 7, 256)  # CLS + 7 x 7 patches, width 256 (the small size class)


def test_a_run_whose_evaluation_failed_is_evaluated_again_without_training_again(tmp_path, monkeypatch):
    calls = []

    def fake_run_logged(cmd, log, env):
        calls.append(cmd[0])
        out = Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])
        if cmd[0] == "lerobot-train":
            (out / "checkpoints" / "last" / "pretrained_model").mkdir(parents=True)
            return 12.0, 1
        if calls.count("lerobot-eval") == 1:
            raise RuntimeError("exit 1: no OpenGL context")
        out.mkdir(parents=True)
        (out / "eval_info.json").write_text(json.dumps({"per_task": [
            {"task_group": "reach-v3", "task_id": 0, "metrics": {"successes": [True, False]}}]}))
        return 3.0, 2

    monkeypatch.setattr(benchmark_success, "run_logged", fake_run_logged)
    args = argparse.Namespace(out=tmp_path, steps=30, tier="S", image_size=64, batch_size=8, eval_episodes=2,
                              threads=1, jobs=1, demos=Demos())
    with pytest.raises(RuntimeError, match="OpenGL"):
        benchmark_success.one_run(args, "reach-v3", "act", 1, Path("clip"), [], "act")
    row = benchmark_success.one_run(args, "reach-v3", "act", 1, Path("clip"), [], "act")
    assert calls == ["lerobot-train", "lerobot-eval", "lerobot-eval"]
    assert row["train_s"] == 12.0 and row["eval_s"] == 3.0 and row["mean_success"] == 50.0
    assert row["runs_seen"] == 2  # the most of training's and evaluation's counts
    benchmark_success.one_run(args, "reach-v3", "act", 1, Path("clip"), ["--policy.chunk_size=8"], "act")
    assert calls[-2:] == ["lerobot-train", "lerobot-eval"]  # other flags: trained anew


def fake_lerobot(second_episode_succeeds):
    """A `run_logged` stand-in: lerobot-train leaves a checkpoint, lerobot-eval a reach-v3 eval_info.json whose
    second episode succeeds when `second_episode_succeeds(checkpoint path)`."""
    def run_logged(cmd, log, env):
        out = Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1])
        if cmd[0] == "lerobot-train":
            (out / "checkpoints" / "last" / "pretrained_model").mkdir(parents=True)
            return 12.0, 1
        second = second_episode_succeeds(next(a for a in cmd if a.startswith("--policy.path=")))
        out.mkdir(parents=True)
        (out / "eval_info.json").write_text(json.dumps({"per_task": [
            {"task_group": "reach-v3", "task_id": 0, "metrics": {"successes": [True, second]}}]}))
        return 3.0, 2
    return run_logged


def test_a_set_run_at_two_budgets_keeps_both_runs_and_rescoring_reads_each_rows_own(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark_success, "run_logged", fake_lerobot(lambda path: "/60steps/" in path))
    rows = []
    for steps in (30, 60):
        args = argparse.Namespace(out=tmp_path, steps=steps, tier="S", image_size=64, batch_size=8, eval_episodes=2,
                                  threads=1, jobs=1, demos=Demos())
        rows.append(benchmark_success.one_run(args, "reach-v3", "act", 1, Path("clip"), [], "act"))
    assert [r["mean_success"] for r in rows] == [50.0, 100.0]
    assert (tmp_path / "reach-v3/act/30steps/seed1/eval/eval_info.json").exists()  # not replaced by the 60-step run
    # Rows of the layout before the budget was in the folder name: scored from it only when its train_done.json
    # records the row's own training command.
    legacy = []
    for seed, recorded in ((2, "same"), (3, "another")):
        folder = tmp_path / "reach-v3/act" / f"seed{seed}"
        (folder / "eval").mkdir(parents=True)
        (folder / "eval/eval_info.json").write_text(json.dumps({"per_task": [
            {"task_group": "reach-v3", "task_id": 0, "metrics": {"successes": [False, False]}}]}))
        row = {**rows[0], "seed": seed, "train_cmd": f"lerobot-train --seed={seed}", "mean_success": 50.0}
        (folder / "train_done.json").write_text(json.dumps(
            {"train_cmd": row["train_cmd"] if recorded == "same" else "lerobot-train --steps=999"}))
        legacy.append(row)
    for r in rows:
        r["mean_success"] = -1.0  # rescoring must recompute these from each row's own folder
    results = tmp_path / "results.jsonl"
    results.write_text("".join(json.dumps(r) + "\n" for r in rows + legacy))
    benchmark_success.rescore(results)
    after = [json.loads(line) for line in results.read_text().splitlines()]
    assert [r["mean_success"] for r in after] == [50.0, 100.0, 0.0, 50.0]
    assert "reach-v3 act seed 3 30 steps" in capsys.readouterr().out  # its folder holds another run: left as it was


def test_a_run_on_other_demos_has_its_own_dataset_folder_and_row_beside_the_plain_run(tmp_path, monkeypatch):
    monkeypatch.setattr(benchmark_success, "run_logged", fake_lerobot(lambda path: "_expertnoise0.2/" in path))
    rows = []
    for demos in (Demos(), Demos(expert_noise=0.2), Demos(post_success_steps=16)):
        args = argparse.Namespace(out=tmp_path, steps=30, tier="S", image_size=64, batch_size=8, eval_episodes=2,
                                  threads=1, jobs=1, demos=demos)
        rows.append(benchmark_success.one_run(args, "reach-v3", "act", 1, Path("clip"), [], "act"))
    plain, dart, past = rows
    assert "expert_noise" not in plain and "post_success_steps" not in plain and dart["expert_noise"] == 0.2
    assert past["post_success_steps"] == 16 and "expert_noise" not in past
    assert f"--dataset.root={tmp_path}/data/reach-v3 " in plain["train_cmd"] + " "
    assert f"--dataset.root={tmp_path}/data/reach-v3_expertnoise0.2 " in dart["train_cmd"] + " "
    assert f"--dataset.root={tmp_path}/data/reach-v3_postsuccess16 " in past["train_cmd"] + " "
    assert [plain["mean_success"], dart["mean_success"], past["mean_success"]] == [50.0, 100.0, 50.0]
    assert (tmp_path / "reach-v3/act/30steps/seed1/eval/eval_info.json").exists()  # not replaced by the other runs
    assert benchmark_success.row_run_folder(tmp_path, dart) == tmp_path / "reach-v3_expertnoise0.2/act/30steps/seed1"
    assert benchmark_success.row_run_folder(tmp_path, past) == tmp_path / "reach-v3_postsuccess16/act/30steps/seed1"
    assert row_demos(past) == Demos(post_success_steps=16) and row_demos(plain) == Demos()


def test_the_harness_counts_the_lerobot_runs_that_share_the_cpu(tmp_path):
    # A fake /proc: a console-script run, a direct exec, something else, and a process that ended mid-scan.
    for pid, argv in (("11", [sys.executable, "/venv/bin/lerobot-train", "--steps=3"]),
                      ("12", ["lerobot-eval", "--seed=1"]), ("13", ["python", "train.py", "lerobot-train"]),
                      ("14", ["bash"])):
        (tmp_path / pid).mkdir()
        (tmp_path / pid / "cmdline").write_bytes(b"\0".join(a.encode() for a in argv) + b"\0")
    (tmp_path / "15" / "cmdline").mkdir(parents=True)  # unreadable, as when a process ends while it is read
    assert benchmark_success.lerobot_runs_live(tmp_path) == 2
    # The real /proc, through run_logged: a process named lerobot-train sees at least itself.
    fake = tmp_path / "lerobot-train"
    fake.write_text("import time; time.sleep(1.5)\n")
    seconds, most = benchmark_success.run_logged([sys.executable, str(fake)], tmp_path / "log", {}, poll_s=0.5)
    assert seconds >= 1.5 and most >= 1


def test_chunk_l1_per_sample_leaves_the_padded_steps_out():
    import torch
    from error_per_task import chunk_l1_per_sample

    target = torch.zeros(2, 4, 2)
    pred = torch.tensor([[[1.0, 3.0]] * 4, [[2.0, 2.0]] * 2 + [[100.0, 100.0]] * 2])
    is_pad = torch.tensor([[False] * 4, [False, False, True, True]])
    per_sample, per_dim = chunk_l1_per_sample(pred, target, is_pad)
    assert per_sample.tolist() == [2.0, 2.0] and per_dim.tolist() == [[1.0, 3.0], [2.0, 2.0]]


def test_chunk_step_change_counts_only_pairs_of_real_steps():
    import torch
    from error_per_task import chunk_step_change

    hop = torch.tensor([[[1.0], [-1.0], [1.0], [-1.0]], [[0.0], [0.5], [1.0], [50.0]]])  # second: last step padded
    is_pad = torch.tensor([[False] * 4, [False, False, False, True]])
    assert chunk_step_change(hop, is_pad).tolist() == [[2.0], [0.5]]


def test_assembly_episode_stage_is_the_first_stage_not_reached():
    import numpy as np
    from assembly_failures import episode_stage

    peg = np.tile([0.0, 0.8, 0.1], (3, 1))
    on_table = np.array([[0.1, 0.6, 0.01]] * 3)
    assert episode_stage(on_table, peg, success=False)["stage"] == "not_lifted"
    # Lifted, 2.5 cm from the peg's axis at best: MetaWorld's 2 cm tolerance is missed.
    near = np.array([[0.1, 0.6, 0.01], [0.025, 0.8, 0.2], [0.07, 0.8, 0.1]])
    row = episode_stage(near, peg, success=False)
    assert row["stage"] == "not_aligned" and row["min_radius_cm"] == 2.5 and row["final_radius_cm"] == 7.0
    over = near.copy()
    over[1, 0] = 0.01
    assert episode_stage(over, peg, success=False)["stage"] == "not_lowered"
    assert episode_stage(over, peg, success=True)["stage"] == "success"
    assert row["offset_xy_cm"] == [2.5, 0.0]
    hand = near + [0.12, 0.0, 0.05]
    assert episode_stage(near, peg, success=False, hand=hand)["hand_offset_xy_cm"] == [14.5, 0.0]


def test_diagnostic_policy_settings_read_values_as_json_and_reject_a_bare_key():
    import pytest
    from assembly_failures import policy_settings

    assert policy_settings(None) == {}
    assert policy_settings(["n_action_steps=1", "temporal_ensemble_coeff=0.01", "ddim_timestep_spacing=trailing"]) == {
        "n_action_steps": 1, "temporal_ensemble_coeff": 0.01, "ddim_timestep_spacing": "trailing"}
    with pytest.raises(ValueError, match="'n_action_steps': expected KEY=VALUE"):
        policy_settings(["n_action_steps"])


def test_assembly_grasp_offset_is_read_where_the_handle_first_rises_and_the_demos_give_the_reference():
    import numpy as np
    from assembly_failures import demo_reference, grasp_offset

    handle = np.array([[0.13, 0.6, 0.02], [0.13, 0.6, 0.03], [0.13, 0.6, 0.05], [0.2, 0.7, 0.1]])
    hand = handle + [[-0.02, 0.0, 0.0], [-0.02, 0.0, 0.0], [-0.011, 0.001, 0.0], [-0.011, 0.0, 0.0]]
    assert grasp_offset(hand, handle) == [-1.1, 0.1]  # step 2: 3 cm above its start (step 1 is only 1 cm)
    assert grasp_offset(hand, np.tile(handle[:1], (4, 1))) is None  # never lifted
    demo = np.zeros((4, 39))
    demo[:, 0:3], demo[:, 4:7], demo[:, 36:39] = hand, handle, [0.08, 0.8, 0.1]
    ref = demo_reference([demo, demo])
    assert ref["demo_grasp_offset_cm"] == [-1.1, 0.1] and ref["pegs"].shape == (2, 3)
    assert ref["demo_hand_offset_xy_cm"] == [round(100 * (0.189 - 0.08), 2), round(100 * (0.7 - 0.8), 2)]
