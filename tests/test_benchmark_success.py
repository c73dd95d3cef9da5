"""The success harness gives every peer the same observations: Tier V adds each one's image input at one size."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from benchmark_success import policy_flags  # noqa: E402


def test_tier_v_flags_give_every_peer_the_images_at_one_size():
    discrete = policy_flags("discrete", 300, Path("clip"), "V", 48)
    assert "--policy.resize_images_to=[48,48]" in discrete and "--policy.vqvae_steps=100" in discrete
    diffusion = policy_flags("diffusion", 300, Path("clip"), "V", 48)
    assert "--policy.crop_shape=[42,42]" in diffusion and "--policy.pretrained_backbone_weights=null" in diffusion
    assert "--policy.pretrained_backbone_weights=null" in policy_flags("act", 300, Path("clip"), "V", 48)
    assert not any("crop_shape" in f for f in policy_flags("diffusion", 300, Path("clip")))  # Tier S: no images
    with pytest.raises(ValueError, match="multi_task_dit has no Tier V row"):
        policy_flags("multi_task_dit", 300, Path("clip"), "V", 48)
