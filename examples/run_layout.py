"""Where the success harness keeps each run (examples/benchmark_success.py writes it, examples/benchmark_report.py
reads it back); standard library only, so the report does not import the simulator to find a folder."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple


def tier_dir(tier: str) -> Path:
    """The harness's `--out` of one tier, as BENCHMARKS.md's commands use it (relative to the repository)."""
    return Path("outputs/bench") / f"tier_{tier.lower()}"


class Demos(NamedTuple):
    """Which demonstrations a run trained on: `metaworld_demos`' `--expert_noise` (DART) and
    `--post_success_steps`. `Demos()` is the protocol's plain ones (every row written before either existed)."""

    expert_noise: float = 0.0
    post_success_steps: int = 0


PLAIN = Demos()


def demos_suffix(demos: Demos) -> str:
    """What sets other demonstrations apart in dataset and run folder names (nothing for the plain ones)."""
    return ((f"_expertnoise{demos.expert_noise:g}" if demos.expert_noise else "")
            + (f"_postsuccess{demos.post_success_steps}" if demos.post_success_steps else ""))


def demos_label(demos: Demos) -> str:
    """How tables and messages name the demonstrations a run trained on."""
    if demos == PLAIN:
        return "plain demos"
    past = f"{demos.post_success_steps} steps past success"
    if not demos.expert_noise:
        return f"demos run {past}"
    return f"DART demos (expert noise {demos.expert_noise:g}" + (f", {past})" if demos.post_success_steps else ")")


def demos_flags(demos: Demos) -> list[str]:
    """`metaworld_demos` flags that write these demonstrations."""
    return ((["--expert_noise", str(demos.expert_noise)] if demos.expert_noise else [])
            + (["--post_success_steps", str(demos.post_success_steps)] if demos.post_success_steps else []))


def demos_fields(demos: Demos) -> dict:
    """A results row's fields for these demonstrations; none for the plain ones, so old rows read the same."""
    return {k: v for k, v in demos._asdict().items() if v}


def row_demos(row: dict) -> Demos:
    """The demonstrations a results row trained on (`demos_fields`; a field the row lacks keeps `Demos`' default)."""
    return Demos(**{field: row[field] for field in Demos._fields if field in row})


def run_folder(out: Path, tasks: str, name: str, steps: int, seed: int, demos: Demos = PLAIN) -> Path:
    """Where one run's training, evaluation and logs live. The budget is part of it: a set trained at two budgets
    (equal updates per task) keeps both runs; so are the demonstrations."""
    return out / (tasks.replace(",", "+") + demos_suffix(demos)) / name / f"{steps}steps" / f"seed{seed}"


def legacy_run_folder(out: Path, tasks: str, name: str, seed: int) -> Path:
    """The layout before the budget was part of a run's folder: a later run of the same set, name and seed at
    another budget reused (and overwrote) it."""
    return out / tasks.replace(",", "+") / name / f"seed{seed}"
