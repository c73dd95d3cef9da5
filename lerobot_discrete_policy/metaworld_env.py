"""MetaWorld with fixed multi-camera views and fast software rendering, registered for `lerobot-eval`.

`--env.type=metaworld_cameras` gives a policy exactly the observations `metaworld_demos --layout cameras` records:
`observation.images.<camera>` at `image_size`, `observation.state` (hand xyz + gripper), optionally
`observation.environment_state` (39-D), the instruction as `task_description`, and MetaWorld's success signal.
With no cameras it is a state-only env (nothing is rendered, no OpenGL needed); with `full_state` the
`observation.state` is the whole 39-D MetaWorld observation (hand xyz + gripper are its first 4 entries), for
policies that read `observation.state` only (LeRobot's `multi_task_dit`).

Rendering: every camera is drawn by the env's own `CameraRig` (`rendering.py`: one `mujoco.Renderer` with its own
EGL context; MSAA, shadows and reflections off).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import OBS_ENV_STATE

from .rendering import CameraRig, camera_env_features, vector_envs

# Camera `corner2` as lerobot's MetaWorld env sets it up: moved, and its frames flipped on both axes.
CORNER2_POS = (0.75, 0.075, 0.7)
FLIPPED_CAMERAS = ("corner2",)
CAMERAS = ("corner", "corner2", "corner3", "topview", "behindGripper", "gripperPOV")


class MetaworldCamerasEnv(gym.Env):
    """One MetaWorld v3 task (MT1, randomized initial state per seed) observed by fixed cameras."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def __init__(
        self,
        task: str,
        cameras: tuple[str, ...] = ("corner2", "corner3"),
        image_size: int = 64,
        environment_state: bool = True,
        episode_length: int = 500,
        instruction: str | None = None,
        full_state: bool = False,
    ):
        """`instruction` replaces the task's own MetaWorld instruction as `task_description` (skill composition).
        `full_state`: `agent_pos` is the 39-D MetaWorld observation instead of hand xyz + gripper."""
        from lerobot.envs.metaworld import TASK_DESCRIPTIONS

        super().__init__()
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"cameras={list(cameras)}: each must be one of {CAMERAS} (or none: state only).")
        if task not in TASK_DESCRIPTIONS:
            raise ValueError(f"Unknown MetaWorld task {task!r} (expected a -v3 task such as 'reach-v3').")
        self.task = task
        self.task_description = instruction if instruction is not None else TASK_DESCRIPTIONS[task]
        self.cameras = tuple(cameras)
        self.image_size = image_size
        self.environment_state = environment_state
        self.full_state = full_state
        self._max_episode_steps = episode_length
        self._env = None  # built lazily, inside the (async) worker that uses it
        self._renderer = None
        self._last_frames: dict[str, np.ndarray] | None = None
        self._steps = 0
        image = spaces.Box(0, 255, (image_size, image_size, 3), dtype=np.uint8)
        obs = {"agent_pos": spaces.Box(-1000.0, 1000.0, (39 if full_state else 4,), dtype=np.float64)}
        if self.cameras:
            obs["pixels"] = spaces.Dict({cam: image for cam in self.cameras})
        if environment_state:
            obs["environment_state"] = spaces.Box(-1000.0, 1000.0, (39,), dtype=np.float64)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

    def _ensure_env(self) -> None:
        if self._env is not None:
            return
        import metaworld
        import mujoco

        mt1 = metaworld.MT1(self.task, seed=42)
        env = mt1.train_classes[self.task]()
        env.set_task(mt1.train_tasks[0])
        env.model.cam_pos[mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, "corner2")] = CORNER2_POS
        env.reset()
        env._freeze_rand_vec = False  # randomize the initial state per reset, seeded by reset(seed=...)
        env.seeded_rand_vec = True
        self._env = env
        if self.cameras:
            self._renderer = CameraRig(
                env.model, env.data, self.cameras, self.image_size, self.image_size, flipped=FLIPPED_CAMERAS
            )

    def render_cameras(self) -> dict[str, np.ndarray]:
        """{camera: (image_size, image_size, 3) uint8}."""
        self._ensure_env()
        return self._renderer.render()

    def render(self) -> np.ndarray:
        """The first camera's view of the current state (the frame `lerobot-eval` writes into its videos). A
        state-only env has no camera and returns a black frame: lerobot-eval films its first episodes regardless,
        and drawing a view only for the video would cost more than the whole state-only rollout."""
        if not self.cameras:
            return np.zeros((self.image_size, self.image_size, 3), dtype=np.uint8)
        if self._last_frames is None:
            self._last_frames = self.render_cameras()
        # The scene has not moved since the last observation was rendered: reuse it instead of drawing it again.
        return self._last_frames[self.cameras[0]]

    def _observation(self, raw_obs: np.ndarray) -> dict[str, Any]:
        obs = {"agent_pos": (raw_obs if self.full_state else raw_obs[:4]).astype(np.float64)}
        if self.cameras:
            self._last_frames = self.render_cameras()
            obs["pixels"] = self._last_frames
        if self.environment_state:
            obs["environment_state"] = raw_obs.astype(np.float64)
        return obs

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._ensure_env()
        super().reset(seed=seed)
        if seed is not None:
            self._env.seed(seed)
        raw_obs, _ = self._env.reset(seed=seed)
        self._raw_obs = raw_obs
        self._steps = 0
        return self._observation(raw_obs), {"is_success": False}

    @property
    def raw_observation(self) -> np.ndarray:
        """The latest 39-D MetaWorld state (what the scripted experts read)."""
        return self._raw_obs

    def step(self, action: np.ndarray):
        self._ensure_env()
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (4,):
            raise ValueError(f"Expected a (4,) MetaWorld action, got shape {action.shape}.")
        raw_obs, reward, _, _, info = self._env.step(np.clip(action, -1.0, 1.0))
        self._raw_obs = raw_obs
        self._steps += 1
        success = bool(info.get("success", 0))
        truncated = self._steps >= self._max_episode_steps
        info = {**info, "task": self.task, "is_success": success}
        return self._observation(raw_obs), float(reward), success, truncated, info

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._env is not None:
            self._env.close()
            self._env = None


@EnvConfig.register_subclass("metaworld_cameras")
@dataclass
class MetaworldCamerasEnvConfig(EnvConfig):
    """`lerobot-eval --env.type=metaworld_cameras --env.task=reach-v3,easy ...`.

    Attributes:
        task: Comma list of MetaWorld `-v3` tasks and/or LeRobot groups (easy, medium, hard, very_hard).
        fps: As LeRobot's MetaWorld env.
        episode_length: Steps before an episode is truncated (MetaWorld's own limit is 500).
        cameras: Fixed cameras, each becoming `observation.images.<camera>`; `[]` for a state-only env (its
            rollout videos are black frames).
        image_size: Square render size of every camera.
        environment_state: Also give the 39-D MetaWorld state as `observation.environment_state`.
        instruction: Give the policy this instruction instead of each task's own (e.g. one composed from two
            training instructions); success is still the scene's task.
        full_state: `observation.state` is the 39-D MetaWorld observation instead of hand xyz + gripper (for
            policies that ignore `observation.environment_state`, e.g. LeRobot's `multi_task_dit`).
    """

    task: str | None = None
    fps: int = 80
    episode_length: int = 500
    cameras: list[str] = field(default_factory=lambda: ["corner2", "corner3"])
    image_size: int = 64
    environment_state: bool = True
    instruction: str | None = None
    full_state: bool = False
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        state_dim = 39 if self.full_state else 4
        self.features, self.features_map = camera_env_features(4, state_dim, self.cameras, (self.image_size,) * 2)
        if self.environment_state:
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(39,))
            self.features_map["environment_state"] = OBS_ENV_STATE

    @property
    def gym_kwargs(self) -> dict:
        return {
            "cameras": tuple(self.cameras),
            "image_size": self.image_size,
            "environment_state": self.environment_state,
            "episode_length": self.episode_length,
            "instruction": self.instruction,
            "full_state": self.full_state,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        from .metaworld_demos import resolve_groups

        if not self.task:
            raise ValueError("--env.task is required: a comma list of MetaWorld -v3 tasks or groups.")
        return {
            group: vector_envs(lambda t: MetaworldCamerasEnv(t, **self.gym_kwargs), tasks, n_envs, use_async_envs)
            for group, tasks in resolve_groups(self.task).items()
        }
