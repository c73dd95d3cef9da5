"""The stage-2 probe measures frames spread over the whole dataset, not its first tasks."""

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from stage2_probe import evenly_spaced  # noqa: E402


def test_evenly_spaced_spans_first_to_last_and_keeps_short_index_sets_whole():
    idx = torch.arange(0, 3000, 3)  # 1000 frames in dataset order
    picked = evenly_spaced(idx, 256)
    assert len(picked) == 256 and len(set(picked.tolist())) == 256
    assert picked[0] == 0 and picked[-1] == 2997
    gaps = picked.diff()
    assert gaps.min() >= 9 and gaps.max() <= 15  # 1000/255 entries apart, in frames of 3
    short = torch.tensor([4, 8, 15])
    assert torch.equal(evenly_spaced(short, 256), short)
