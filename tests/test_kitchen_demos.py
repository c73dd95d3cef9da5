import numpy as np
import pytest

from lerobot_discrete_policy.kitchen_demos import DEFAULT_TASKS, expert_episode, generate
from lerobot_discrete_policy.kitchen_env import INSTRUCTIONS, FrankaKitchenCamerasEnv


@pytest.mark.parametrize("task", DEFAULT_TASKS)
def test_expert_completes_its_sub_task(task):
    env = FrankaKitchenCamerasEnv(task, cameras=("left_cap",), image_size=8)
    frames, success = expert_episode(env, seed=3)
    env.close()
    assert success, f"the {task} expert failed from seed 3"
    actions = np.stack([f["action"] for f in frames])
    assert actions.shape[1] == 7 and np.abs(actions).max() <= 1.0


def test_generate_writes_a_droid_style_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rates = generate(["slide cabinet", "light switch"], 1, tmp_path / "ds", image_size=16)
    assert set(rates) == {"slide cabinet", "light switch"} and all(0 < r <= 1 for r in rates.values())
    ds = LeRobotDataset("local/franka_kitchen", root=tmp_path / "ds")
    assert ds.num_episodes == 2 and ds.fps == 12
    item = ds[0]
    assert item["observation.images.left_cap"].shape == (3, 16, 16)
    assert item["observation.images.right_cap"].shape == (3, 16, 16)
    assert item["observation.state"].shape == (9,) and item["action"].shape == (7,)
    assert item["task"] == INSTRUCTIONS["slide cabinet"]
