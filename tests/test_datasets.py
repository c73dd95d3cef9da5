import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy, make_pre_post_processors

from lerobot_discrete_policy.datasets import write_dataset

from conftest import TASKS, make_tiny_config

FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
    "action": {"dtype": "float32", "shape": (2,), "names": None},
}


def _write(root, lengths, poison=None):
    """Episodes of the given lengths; `poison` = (episode, key, value) puts one bad value into that episode."""

    def episode(i, n):
        for t in range(n):
            frame = {"observation.state": np.full(2, t, np.float32), "action": np.full(2, i + t, np.float32)}
            if poison and poison[0] == i and t == 1:
                frame[poison[1]] = np.array([poison[2], 0.0], np.float32)
            yield {**frame, "task": TASKS[i % 2]}

    return write_dataset(root, "local/bad", 10, FEATURES, (episode(i, n) for i, n in enumerate(lengths)))


def _policy_config(text_encoder_path, root):
    meta = LeRobotDatasetMetadata("local/bad", root=root)
    cfg = make_tiny_config(text_encoder_path, [], state_dim=2, action_dim=2)
    cfg.input_features, cfg.output_features = {}, {}  # filled from the dataset, as lerobot-train does
    return cfg, meta


@pytest.mark.parametrize(("key", "value"), [("action", np.nan), ("observation.state", np.inf)])
def test_non_finite_values_are_refused_naming_key_and_episode(text_encoder_path, tmp_path, key, value):
    root = _write(tmp_path / "ds", [5, 5, 5], poison=(1, key, value))
    cfg, meta = _policy_config(text_encoder_path, root)
    with pytest.raises(ValueError, match=rf"NaN/Inf values: '{key}' in episodes \[1\]"):
        make_policy(cfg, ds_meta=meta)  # what lerobot-train calls, before any training step


def test_episodes_shorter_than_the_chunk_are_padded_and_train(text_encoder_path, tmp_path):
    root = _write(tmp_path / "ds", [3, 2])  # chunk_size is 4
    cfg, meta = _policy_config(text_encoder_path, root)
    policy = make_policy(cfg, ds_meta=meta)
    ds = LeRobotDataset("local/bad", root=root, delta_timestamps={"action": [i / 10 for i in range(4)]})
    item = ds[1]  # frame 1 of the 3-frame episode 0: steps 3 is past the end
    assert item["action_is_pad"].tolist() == [False, False, True, True]
    # LeRobot pads by repeating the episode's last action: the chunk reads as "hold still"
    assert torch.equal(item["action"][1], item["action"][2]) and torch.equal(item["action"][1], item["action"][3])
    assert policy.training_instructions == set(TASKS)
    preprocessor, _ = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    batch = preprocessor(torch.utils.data.default_collate([ds[i] for i in range(len(ds))]))
    loss, _ = policy.forward(batch)  # the L1 term skips the padded steps (tests/test_vqvae.py)
    assert torch.isfinite(loss)
