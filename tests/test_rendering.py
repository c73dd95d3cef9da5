import gymnasium as gym
import numpy as np
from gymnasium import spaces
from lerobot.configs.types import FeatureType
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_discrete_policy.rendering import camera_env_features, vector_envs


class TaskEnv(gym.Env):
    """Observes which task built it, so a test can tell the vector envs apart without a simulator."""

    def __init__(self, task: str):
        self.task = task
        self.observation_space = spaces.Box(0, 10, (1,), dtype=np.float32)
        self.action_space = spaces.Box(-1, 1, (1,), dtype=np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([len(self.task)], dtype=np.float32), {}

    def step(self, action):
        return np.array([len(self.task)], dtype=np.float32), 0.0, False, False, {}


def test_camera_features_are_height_by_width_and_map_to_lerobot_keys():
    features, features_map = camera_env_features(14, 12, ["top", "left_wrist"], (48, 64))
    assert features[ACTION].shape == (14,) and features[ACTION].type is FeatureType.ACTION
    assert features["pixels/top"].shape == (48, 64, 3) and features["pixels/top"].type is FeatureType.VISUAL
    assert features["agent_pos"].shape == (12,) and features["agent_pos"].type is FeatureType.STATE
    assert features_map == {ACTION: ACTION, "agent_pos": OBS_STATE, "pixels/top": "observation.images.top",
                            "pixels/left_wrist": "observation.images.left_wrist"}
    state_only, _ = camera_env_features(4, 4, [], (64, 64))
    assert set(state_only) == {ACTION, "agent_pos"}


def test_vector_envs_give_each_task_its_own_envs_async_only_when_asked_and_useful():
    envs = vector_envs(TaskEnv, ["a", "bbb"], n_envs=2, use_async_envs=False)
    assert list(envs) == [0, 1] and all(isinstance(v, gym.vector.SyncVectorEnv) for v in envs.values())
    assert [envs[tid].reset(seed=0)[0][:, 0].tolist() for tid in envs] == [[1, 1], [3, 3]]
    one = vector_envs(TaskEnv, ["a"], n_envs=1, use_async_envs=True)
    assert isinstance(one[0], gym.vector.SyncVectorEnv)  # one env gains nothing from a worker process
    workers = vector_envs(TaskEnv, ["cc"], n_envs=2, use_async_envs=True)
    try:
        assert isinstance(workers[0], gym.vector.AsyncVectorEnv)
        assert workers[0].reset(seed=0)[0][:, 0].tolist() == [2, 2]
    finally:
        workers[0].close()
    for v in (*envs.values(), one[0]):
        v.close()
