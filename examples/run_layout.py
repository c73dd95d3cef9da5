"""Where the success harness keeps each run (examples/benchmark_success.py writes it, examples/benchmark_report.py
reads it back); standard library only, so the report does not import the simulator to find a folder."""

from __future__ import annotations

from pathlib import Path


def tier_dir(tier: str) -> Path:
    """The harness's `--out` of one tier, as BENCHMARKS.md's commands use it (relative to the repository)."""
    return Path("outputs/bench") / f"tier_{tier.lower()}"


def run_folder(out: Path, tasks: str, name: str, steps: int, seed: int) -> Path:
    """Where one run's training, evaluation and logs live. The budget is part of it: a set trained at two budgets
    (equal updates per task) keeps both runs."""
    return out / tasks.replace(",", "+") / name / f"{steps}steps" / f"seed{seed}"


def legacy_run_folder(out: Path, tasks: str, name: str, seed: int) -> Path:
    """The layout before the budget was part of a run's folder: a later run of the same set, name and seed at
    another budget reused (and overwrote) it."""
    return out / tasks.replace(",", "+") / name / f"seed{seed}"
