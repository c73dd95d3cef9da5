"""examples/error_per_task.py's pure parts (its whole run on a trained checkpoint is in test_cli's state-only test)."""

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from error_per_task import same_task_partners  # noqa: E402


def test_each_frame_gets_a_frame_of_its_task_from_another_demonstration_where_there_is_one():
    tasks = ["reach", "reach", "reach", "push", "push", "door"]
    episodes = [0, 0, 1, 20, 20, 40]
    for seed in range(5):
        partners = same_task_partners(tasks, episodes, torch.Generator().manual_seed(seed))
        assert partners[0] == 2 and partners[1] == 2 and partners[2] in (0, 1)  # another demonstration of reach
        assert partners[3] == 4 and partners[4] == 3  # push has one demonstration here: another frame of it
        assert partners[5] is None  # door's only frame has no partner
