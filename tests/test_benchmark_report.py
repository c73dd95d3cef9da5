"""The benchmark report turns measured JSON lines into tables without inventing or dropping numbers."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from benchmark_report import embodiment_table, missing, speed_table, success_tables  # noqa: E402


def _row(policy, seed, a, b):
    return {"tier": "S", "tasks": "reach-v3,push-v3", "policy": policy, "seed": seed, "steps": 10, "batch_size": 4,
            "eval_episodes_per_task": 10, "per_task_success": {"reach-v3": a, "push-v3": b},
            "mean_success": (a + b) / 2, "train_s": 1.0, "eval_s": 2.0, "train_cmd": "lerobot-train ...",
            "eval_cmd": "lerobot-eval ...", "date": "d", "machine": "m", "commit": "c", "jobs": 2, "threads": 1}


def test_success_table_means_spread_and_gap():
    rows = [_row("discrete", 1, 80, 60), _row("discrete", 2, 60, 40), _row("act", 1, 50, 30)]
    md, summary = success_tables(rows)
    mean, spread, n = summary[("S", "reach-v3,push-v3")]["discrete"]
    assert (mean, n) == (60.0, 2) and spread == "14.1"  # sd of (70, 50)
    assert summary[("S", "reach-v3,push-v3")]["act"] == (40.0, "n/a (1 seed)", 1)
    assert "| `discrete` | 70 | 50 | **60.0** | 14.1 | 1,2 |" in md
    assert "`discrete` minus the best peer (`act`): **+20.0 points** (meets" in md
    gaps = missing(rows, [])
    assert any("3 training seeds" in g and "discrete on reach-v3,push-v3" in g for g in gaps)
    assert any("Tier S MT10" in g for g in gaps) and any("speed table" in g for g in gaps)


def test_speed_ratios_are_computed_from_the_rows():
    common = {"chunks_timed": 3, "chunk_p90_ms": 1.0, "peak_rss_MB": 1.0, "params_M": 1.0, "date": "d",
              "machine": "m", "torch_threads": 2, "train_batch_size": 8, "command": "python examples/benchmark_speed.py"}
    rows = [
        {**common, "setup": "discrete (paper size)", "n_action_steps": 16, "chunk_p50_ms": 160.0, "per_action_ms": 10.0,
         "train_stage1_samples_per_s": 4.0, "train_stage2_samples_per_s": 8.0},
        {**common, "setup": "diffusion (default, DDPM-100)", "n_action_steps": 8, "chunk_p50_ms": 8000.0,
         "per_action_ms": 1000.0, "train_samples_per_s": 2.0},
        {**common, "setup": "act (default)", "n_action_steps": 100, "chunk_p50_ms": 100.0, "per_action_ms": 2.0,
         "train_samples_per_s": 2.0},
    ]
    md = speed_table(rows)
    assert "**100.0x** faster than LeRobot's default Diffusion Policy (target: 100x: met)" in md
    assert "**5.0x** ACT's time (target: within 3x: missed)" in md
    assert "stage 1 2.00x, stage 2 4.00x" in md


def test_embodiment_table_shows_expert_and_policies_per_task():
    common = {"embodiment": "kitchen", "tasks": "light switch,slide cabinet", "episodes_per_task": 10, "steps": 100,
              "batch_size": 8, "train_s": 5.0, "eval_s": 6.0, "commit": "c", "date": "d", "command": "job",
              "expert_success": {"light switch": 100.0, "slide cabinet": 50.0}}
    rows = [{**common, "policy": "act", "per_task_success": {"light switch": 20.0, "slide cabinet": 0.0},
             "mean_success": 10.0},
            {**common, "policy": "discrete", "per_task_success": {"light switch": 90.0, "slide cabinet": 40.0},
             "mean_success": 65.0}]
    md = embodiment_table(rows)
    assert "| scripted expert (demo generation) | 100 % | 50 % | | | | |" in md
    lines = md.splitlines()
    discrete = lines.index("| `discrete` | 90 % | 40 % | 65.0 % | 100 x 8 | 5 | 6 |")
    assert discrete < lines.index("| `act` | 20 % | 0 % | 10.0 % | 100 x 8 | 5 | 6 |")  # best first
    assert embodiment_table([]).startswith("Not measured yet")
