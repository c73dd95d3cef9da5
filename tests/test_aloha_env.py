import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.utils import preprocess_observation

from lerobot_discrete_policy.aloha_env import INSTRUCTIONS, AlohaCamerasEnv, AlohaCamerasEnvConfig, resolve_task


def test_four_cameras_render_and_the_start_pose_holds():
    env = AlohaCamerasEnv("transfer_cube", observation_height=24, observation_width=32, episode_length=3)
    obs, _ = env.reset(seed=0)
    assert env.task_description == INSTRUCTIONS["transfer_cube"]
    assert set(obs["pixels"]) == {"top", "angle", "left_wrist", "right_wrist"}
    for img in obs["pixels"].values():
        assert img.shape == (24, 32, 3) and img.dtype == np.uint8 and img.std() > 5
    start = obs["agent_pos"].copy()
    assert start.shape == (14,)
    flags = []
    for _ in range(3):
        obs, reward, success, truncated, info = env.step(start)
        flags.append(truncated)
    assert flags == [False, False, True] and not success and reward == 0
    np.testing.assert_allclose(obs["agent_pos"][:6], start[:6], atol=0.05)  # joint-position control holds the pose
    np.testing.assert_array_equal(env.render(), obs["pixels"]["top"])
    env.close()


def test_reset_seeds_the_objects_as_gym_aloha_does():
    from gym_aloha.utils import sample_insertion_pose

    env = AlohaCamerasEnv("AlohaInsertion-v0", cameras=("top",), observation_height=8, observation_width=8)
    env.reset(seed=7)
    peg, socket = sample_insertion_pose(7)
    np.testing.assert_allclose(env.physics.data.qpos[16:19], peg[:3], atol=1e-6)
    np.testing.assert_allclose(env.physics.data.qpos[23:26], socket[:3], atol=1e-6)
    env.close()


def test_bad_input_is_refused_with_the_expected_form():
    with pytest.raises(ValueError, match="Unknown ALOHA task 'stack'"):
        resolve_task("stack")
    assert resolve_task("gym_aloha/AlohaTransferCube-v0") == "transfer_cube"
    with pytest.raises(ValueError, match="each must be one of"):
        AlohaCamerasEnv("insertion", cameras=("wrist",))
    env = AlohaCamerasEnv("insertion", cameras=("top",), observation_height=8, observation_width=8)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(14,\) ALOHA joint-position action, got shape \(4,\)"):
        env.step(np.zeros(4))
    env.close()


def test_config_is_registered_and_its_observations_reach_lerobot_keys():
    cfg = EnvConfig.get_choice_class("aloha_cameras")(task="transfer_cube,insertion", cameras=["top", "left_wrist"],
                                                       observation_height=16, observation_width=24)
    assert isinstance(cfg, AlohaCamerasEnvConfig)
    assert cfg.features["pixels/top"].shape == (16, 24, 3) and cfg.features["agent_pos"].shape == (14,)
    envs = cfg.create_envs(n_envs=1)
    assert list(envs) == ["aloha"] and sorted(envs["aloha"]) == [0, 1]
    vec = envs["aloha"][1]
    obs, _ = vec.reset(seed=[0])
    batch = preprocess_observation(obs)
    assert batch["observation.images.left_wrist"].shape == (1, 3, 16, 24)
    assert batch["observation.state"].shape == (1, 14)
    assert list(vec.call("task_description")) == [INSTRUCTIONS["insertion"]]
    for v in envs["aloha"].values():
        v.close()
