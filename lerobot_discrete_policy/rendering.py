"""What the plugin's camera envs share: fixed-camera rendering (fast software OpenGL, one context per env), the
LeRobot features of their observations, and their vector envs for `lerobot-eval`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

import gymnasium as gym
import numpy as np
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE


class CameraRig:
    """Draws named cameras of a MuJoCo model with one `mujoco.Renderer` — its own EGL context, made current before
    every render, so many envs in one process (or in async workers) each draw their own scene — with MSAA, shadows
    and reflections off, several times faster with software OpenGL. `flipped` cameras are flipped on both axes (as
    LeRobot's MetaWorld env flips `corner2`)."""

    def __init__(self, model, data, cameras: tuple[str, ...], height: int, width: int, flipped: tuple[str, ...] = ()):
        import mujoco

        self.data, self.cameras, self.flipped = data, tuple(cameras), tuple(flipped)
        model.vis.quality.offsamples = 0
        self._renderer = mujoco.Renderer(model, height, width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def render(self) -> dict[str, np.ndarray]:
        """{camera: (height, width, 3) uint8} of the current state."""
        frames = {}
        for cam in self.cameras:
            self._renderer._gl_context.make_current()
            self._renderer.update_scene(self.data, camera=cam)
            img = self._renderer.render()
            frames[cam] = np.ascontiguousarray(np.flip(img, (0, 1)) if cam in self.flipped else img.copy())
        return frames

    def close(self) -> None:
        self._renderer.close()


def camera_env_features(
    action_dim: int, state_dim: int, cameras: Sequence[str], image_shape: tuple[int, int]
) -> tuple[dict[str, PolicyFeature], dict[str, str]]:
    """An `EnvConfig`'s `features` and `features_map` for an env that observes `{"pixels": {camera: (H, W, 3)},
    "agent_pos": (state_dim,)}` and takes `(action_dim,)` actions; `image_shape` is (H, W)."""
    features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))}
    features_map = {ACTION: ACTION, "agent_pos": OBS_STATE}
    for cam in cameras:
        key = f"pixels/{cam}"
        features[key] = PolicyFeature(type=FeatureType.VISUAL, shape=(*image_shape, 3))
        features_map[key] = f"{OBS_IMAGES}.{cam}"
    features["agent_pos"] = PolicyFeature(type=FeatureType.STATE, shape=(state_dim,))
    return features, features_map


def vector_envs(
    make_env: Callable[[str], gym.Env], tasks: Sequence[str], n_envs: int, use_async_envs: bool
) -> dict[int, gym.vector.VectorEnv]:
    """`{task id: n_envs copies of make_env(task)}`, the per-group value `EnvConfig.create_envs` returns. Async
    workers start by forkserver: each builds its own simulator and EGL context, none inherits the parent's."""
    if use_async_envs and n_envs > 1:
        vector_env = partial(gym.vector.AsyncVectorEnv, context="forkserver")
    else:
        vector_env = gym.vector.SyncVectorEnv
    return {tid: vector_env([lambda t=task: make_env(t) for _ in range(n_envs)]) for tid, task in enumerate(tasks)}
