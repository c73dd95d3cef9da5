"""Where the success harness keeps each run (examples/benchmark_success.py writes it, examples/benchmark_report.py
reads it back); standard library only, so the report does not import the simulator to find a folder."""

from __future__ import annotations

from pathlib import Path


def tier_dir(tier: str) -> Path:
    """The harness's `--out` of one tier, as BENCHMARKS.md's commands use it (relative to the repository)."""
    return Path("outputs/bench") / f"tier_{tier.lower()}"


def demos_suffix(expert_noise: float) -> str:
    """What sets DART demonstrations (`metaworld_demos --expert_noise`) apart in dataset and run folder names."""
    return f"_expertnoise{expert_noise:g}" if expert_noise else ""


def demos_label(expert_noise: float) -> str:
    """How tables and messages name the demonstrations a run trained on."""
    return f"DART demos (expert noise {expert_noise:g})" if expert_noise else "plain demos"


def row_expert_noise(row: dict) -> float:
    """The expert noise of the demonstrations a results row trained on: 0 (the protocol's plain demonstrations)
    where the row has no `expert_noise` field, as every row written before DART existed."""
    return row.get("expert_noise", 0.0)


def run_folder(out: Path, tasks: str, name: str, steps: int, seed: int, expert_noise: float = 0.0) -> Path:
    """Where one run's training, evaluation and logs live. The budget is part of it: a set trained at two budgets
    (equal updates per task) keeps both runs; so are the demonstrations (`expert_noise`)."""
    return out / (tasks.replace(",", "+") + demos_suffix(expert_noise)) / name / f"{steps}steps" / f"seed{seed}"


def legacy_run_folder(out: Path, tasks: str, name: str, seed: int) -> Path:
    """The layout before the budget was part of a run's folder: a later run of the same set, name and seed at
    another budget reused (and overwrote) it."""
    return out / tasks.replace(",", "+") / name / f"seed{seed}"
