import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.utils import preprocess_observation

from lerobot_discrete_policy.kitchen_env import INSTRUCTIONS, FrankaKitchenCamerasEnv, FrankaKitchenEnvConfig
from lerobot_discrete_policy.kitchen_env import resolve_task


def test_two_external_cameras_render_and_reset_noise_is_seeded():
    env = FrankaKitchenCamerasEnv("slide cabinet", image_size=24)
    obs, _ = env.reset(seed=0)
    assert env.task_description == INSTRUCTIONS["slide cabinet"]
    assert set(obs["pixels"]) == {"left_cap", "right_cap"}
    for img in obs["pixels"].values():
        assert img.shape == (24, 24, 3) and img.dtype == np.uint8 and img.std() > 5
    assert not np.array_equal(obs["pixels"]["left_cap"], obs["pixels"]["right_cap"])
    assert obs["agent_pos"].shape == (9,)
    again, _ = env.reset(seed=0)
    other, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs["agent_pos"], again["agent_pos"])
    assert np.abs(obs["agent_pos"][:7] - other["agent_pos"][:7]).max() > 0.01
    env.close()


def test_end_effector_command_moves_the_gripper_that_way():
    """The 7-D action is an end-effector velocity: +z lifts the gripper, -x moves it left, orientation held
    (open loop the gravity-loaded arm also sags a little; the expert's PI controller takes that out)."""
    env = FrankaKitchenCamerasEnv("light switch", cameras=("left_cap",), image_size=8)
    env.reset(seed=0)
    p0, r0 = env.site_pose()
    for _ in range(5):
        env.step(np.array([0, 0, 0.6, 0, 0, 0, -1.0]))
    p1, _ = env.site_pose()
    for _ in range(5):
        env.step(np.array([-0.6, 0, 0, 0, 0, 0, -1.0]))
    p2, r2 = env.site_pose()
    lift, left = p1 - p0, p1 - p2
    assert lift[2] > 0.02 and np.abs(lift[:2]).max() < lift[2] / 2
    assert left[0] > 0.02 and np.abs(left[1:]).max() < left[0]
    assert np.abs(r2 - r0).max() < 0.25  # ~10 degrees of open-loop drift in 10 steps
    env.close()


def test_bad_input_is_refused_with_the_expected_form():
    with pytest.raises(ValueError, match="Unknown FrankaKitchen sub-task 'kettle'"):
        resolve_task("kettle")
    assert resolve_task("slide_cabinet") == "slide cabinet"
    with pytest.raises(ValueError, match="give one or more of"):
        FrankaKitchenCamerasEnv("microwave", cameras=("wrist",))
    env = FrankaKitchenCamerasEnv("microwave", cameras=("left_cap",), image_size=8)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(7,\) end-effector action .* got shape \(9,\)"):
        env.step(np.zeros(9))
    env.close()


def test_config_is_registered_and_its_observations_reach_lerobot_keys():
    cfg = EnvConfig.get_choice_class("franka_kitchen")(task="light switch,bottom burner", image_size=16)
    assert isinstance(cfg, FrankaKitchenEnvConfig)
    assert cfg.features["pixels/right_cap"].shape == (16, 16, 3) and cfg.features["action"].shape == (7,)
    envs = cfg.create_envs(n_envs=1)
    assert list(envs) == ["kitchen"] and sorted(envs["kitchen"]) == [0, 1]
    obs, _ = envs["kitchen"][1].reset(seed=[0])
    batch = preprocess_observation(obs)
    assert batch["observation.images.left_cap"].shape == (1, 3, 16, 16)
    assert batch["observation.state"].shape == (1, 9)
    assert list(envs["kitchen"][1].call("task_description")) == [INSTRUCTIONS["bottom burner"]]
    for v in envs["kitchen"].values():
        v.close()
