import numpy as np
import pytest

from lerobot_discrete_policy.aloha_demos import axis_angle_quat, expert_actions, generate, quat_rotate
from lerobot_discrete_policy.aloha_env import INSTRUCTIONS, SUCCESS_REWARD, AlohaCamerasEnv


def test_quaternion_helpers_rotate_like_their_axis_angle():
    q = axis_angle_quat((0, 0, 1), 90)
    np.testing.assert_allclose(quat_rotate(q, np.array([1.0, 0, 0])), [0, 1, 0], atol=1e-12)
    pitch = axis_angle_quat((0, 1, 0), 60)  # the experts' grasp pitch: the x axis (fingers) tilts downwards
    assert quat_rotate(pitch, np.array([1.0, 0, 0]))[2] == pytest.approx(-np.sin(np.deg2rad(60)))


def test_transfer_cube_expert_succeeds_in_the_joint_scene():
    """The expert's joint actions, replayed where lerobot-eval runs, hand the cube over (gym-aloha's reward 4)."""
    actions = expert_actions("transfer_cube", seed=0)
    assert actions.shape == (400, 14) and np.isfinite(actions).all()
    env = AlohaCamerasEnv("transfer_cube", cameras=("top",), observation_height=8, observation_width=8)
    env.reset(seed=0)
    rewards = [env.step(a)[1] for a in actions]
    env.close()
    assert max(rewards) == SUCCESS_REWARD


def test_generate_writes_a_cameras_layout_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rates = generate(["transfer_cube"], 1, tmp_path / "ds", cameras=["top", "left_wrist"], height=12, width=16)
    assert 0 < rates["transfer_cube"] <= 1
    ds = LeRobotDataset("local/aloha", root=tmp_path / "ds")
    assert ds.num_episodes == 1 and ds.num_frames == 400 and ds.fps == 50
    item = ds[0]
    assert item["observation.images.top"].shape == (3, 12, 16)
    assert item["observation.images.left_wrist"].shape == (3, 12, 16)
    assert item["observation.state"].shape == (14,) and item["action"].shape == (14,)
    assert item["task"] == INSTRUCTIONS["transfer_cube"]
