import numpy as np
import pytest

from lerobot_discrete_policy.aloha_demos import axis_angle_quat, expert_actions, generate, quat_rotate
from lerobot_discrete_policy.aloha_env import INSTRUCTIONS, SUCCESS_REWARD, AlohaCamerasEnv


def test_quaternion_helpers_rotate_like_their_axis_angle():
    q = axis_angle_quat((0, 0, 1), 90)
    np.testing.assert_allclose(quat_rotate(q, np.array([1.0, 0, 0])), [0, 1, 0], atol=1e-12)
    pitch = axis_angle_quat((0, 1, 0), 60)  # the experts' grasp pitch: the x axis (fingers) tilts downwards
    assert quat_rotate(pitch, np.array([1.0, 0, 0]))[2] == pytest.approx(-np.sin(np.deg2rad(60)))


@pytest.mark.parametrize("task", ["transfer_cube", "insertion"])
def test_expert_succeeds_in_the_joint_scene(task):
    """The expert's joint actions, replayed where lerobot-eval runs, finish the task (gym-aloha's reward 4: cube
    held by the left gripper; peg touching the socket's pin)."""
    actions = expert_actions(task, seed=0)
    assert actions.shape == (400, 14) and np.isfinite(actions).all()
    env = AlohaCamerasEnv(task, cameras=("top",), observation_height=8, observation_width=8)
    env.reset(seed=0)
    rewards = [env.step(a)[1] for a in actions]
    env.close()
    assert max(rewards) == SUCCESS_REWARD


def test_insertion_servo_aims_the_peg_tip_at_the_socket_mouth():
    """With the peg level on the socket's axis 20 cm away, the servo's target moves the gripper by exactly the
    tip's offset from the way-point `INSERT_FROM` beyond the mouth, along the socket's axis."""
    from lerobot_discrete_policy.aloha_demos import (
        INSERT_FROM,
        PEG_HALF_LENGTH,
        SOCKET_HALF_LENGTH,
        T_SERVO,
        _link_pose,
        insertion_servo,
    )

    env = AlohaCamerasEnv("insertion", cameras=("top",), observation_height=8, observation_width=8)
    env.reset(seed=0)
    physics = env.physics
    qpos = physics.data.qpos
    qpos[16:19], qpos[19:23] = [0.2, 0.5, 0.15], [1, 0, 0, 0]  # peg
    qpos[23:26], qpos[26:30] = [0.0, 0.5, 0.15], [1, 0, 0, 0]  # socket, axis +x
    physics.forward()
    link, quat = _link_pose(physics, "right")
    xyz, _ = insertion_servo(physics, T_SERVO, quat)
    tip_x = 0.2 - PEG_HALF_LENGTH
    want_x = SOCKET_HALF_LENGTH + INSERT_FROM
    np.testing.assert_allclose(xyz - link, [want_x - tip_x, 0.0, 0.0], atol=1e-9)
    env.close()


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
