import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.metaworld import TASK_POLICY_MAPPING
from lerobot.envs.utils import preprocess_observation

from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnv, MetaworldCamerasEnvConfig


def _not_black(img: np.ndarray) -> bool:
    return img.dtype == np.uint8 and img.mean() > 20 and img.std() > 10


def test_expert_succeeds_and_every_camera_renders():
    env = MetaworldCamerasEnv("reach-v3", ("corner2", "corner3", "topview"), image_size=48, episode_length=200)
    obs, _ = env.reset(seed=0)
    assert env.task_description == "Reach a goal position"
    assert set(obs["pixels"]) == {"corner2", "corner3", "topview"}
    assert all(_not_black(img) and img.shape == (48, 48, 3) for img in obs["pixels"].values())
    assert obs["agent_pos"].shape == (4,) and obs["environment_state"].shape == (39,)
    expert = TASK_POLICY_MAPPING["reach-v3"]()
    success = False
    for _ in range(200):
        obs, _, success, truncated, info = env.step(expert.get_action(env.raw_observation))
        if success or truncated:
            break
    assert success and info["is_success"]
    # render() (what lerobot-eval writes into its videos) shows the state of the last observation
    np.testing.assert_array_equal(env.render(), obs["pixels"]["corner2"])
    np.testing.assert_array_equal(env.render(), env.render_cameras()["corner2"])
    env.close()


def test_episode_length_truncates():
    env = MetaworldCamerasEnv("reach-v3", ("corner2",), image_size=32, episode_length=3, environment_state=False)
    obs, _ = env.reset(seed=0)
    assert "environment_state" not in obs
    flags = [env.step(np.zeros(4))[3] for _ in range(3)]
    assert flags == [False, False, True]
    env.close()


def test_many_envs_in_one_process_each_render_their_own_scene():
    envs = [MetaworldCamerasEnv(t, ("corner2",), image_size=48) for t in ("reach-v3", "drawer-close-v3")]
    frames = [env.reset(seed=0)[0]["pixels"]["corner2"] for env in envs]
    frames += [env.step(np.zeros(4))[0]["pixels"]["corner2"] for env in envs]
    assert all(_not_black(f) for f in frames)
    assert not np.array_equal(frames[2], frames[3])  # two different scenes, not one shared buffer
    for env in envs:
        env.close()


def test_registered_config_and_async_vector_envs():
    cfg = EnvConfig.get_choice_class("metaworld_cameras")(task="reach-v3,drawer-close-v3", cameras=["corner2"],
                                                        image_size=32, episode_length=5)
    assert isinstance(cfg, MetaworldCamerasEnvConfig)
    assert cfg.features_map["pixels/corner2"] == "observation.images.corner2"
    envs = cfg.create_envs(n_envs=2, use_async_envs=True)
    assert set(envs) == {"reach-v3", "drawer-close-v3"}
    vec = envs["reach-v3"][0]
    assert isinstance(vec, gym.vector.AsyncVectorEnv)
    obs, _ = vec.reset(seed=[0, 1])
    batch = preprocess_observation(obs)
    assert batch["observation.images.corner2"].shape == (2, 3, 32, 32)
    assert batch["observation.environment_state"].shape == (2, 39)
    assert batch["observation.images.corner2"].mean() > 0.08
    assert list(vec.call("task_description")) == ["Reach a goal position"] * 2
    assert vec.call("_max_episode_steps")[0] == 5
    for group in envs.values():
        for v in group.values():
            v.close()


def test_unknown_camera_or_task_is_refused():
    with pytest.raises(ValueError, match="cameras"):
        MetaworldCamerasEnv("reach-v3", ("nope",))
    with pytest.raises(ValueError, match="reach-v9"):
        MetaworldCamerasEnv("reach-v9")


def test_instruction_override_for_skill_composition():
    cfg = MetaworldCamerasEnvConfig(task="reach-v3,drawer-close-v3", cameras=["corner2"], image_size=32,
                                    instruction="Reach a goal position and then push and close a drawer")
    envs = cfg.create_envs(n_envs=1)
    for group in envs.values():
        vec = group[0]
        assert list(vec.call("task_description")) == ["Reach a goal position and then push and close a drawer"]
        vec.close()
    assert MetaworldCamerasEnv("drawer-close-v3").task_description == "Push and close a drawer"


def test_state_only_env_renders_nothing_and_full_state_is_the_whole_observation():
    env = MetaworldCamerasEnv("reach-v3", (), episode_length=5)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"agent_pos", "environment_state"} and env._renderer is None
    assert obs["agent_pos"].shape == (4,)
    frame = env.render()  # lerobot-eval films its first episodes even without cameras
    assert frame.shape == (64, 64, 3) and frame.max() == 0
    full = MetaworldCamerasEnv("reach-v3", (), environment_state=False, full_state=True)
    obs_full, _ = full.reset(seed=0)
    assert set(obs_full) == {"agent_pos"} and obs_full["agent_pos"].shape == (39,)
    np.testing.assert_array_equal(obs_full["agent_pos"][:4], obs["agent_pos"])
    np.testing.assert_array_equal(obs_full["agent_pos"], obs["environment_state"])
    cfg = MetaworldCamerasEnvConfig(task="reach-v3", cameras=[], environment_state=False, full_state=True)
    assert cfg.features_map == {"action": "action", "agent_pos": "observation.state"}
    assert cfg.features["agent_pos"].shape == (39,)
    batch = preprocess_observation(cfg.create_envs(n_envs=2)["reach-v3"][0].reset(seed=[0, 1])[0])
    assert set(batch) == {"observation.state"} and batch["observation.state"].shape == (2, 39)
    env.close()
    full.close()


def test_a_headless_lerobot_process_renders_without_mujoco_gl_set():
    """lerobot-eval on a machine with no display and no MUJOCO_GL: plugin discovery must pick EGL before mujoco loads."""
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnv\n"
        "env = MetaworldCamerasEnv('reach-v3', ('corner2',), image_size=32)\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(obs['pixels']['corner2'].shape, obs['pixels']['corner2'].max() > 0)\n"
    )
    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=clean)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["(32,", "32,", "3)", "True"]
