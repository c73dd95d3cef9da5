"""Franka Panda in gymnasium-robotics' FrankaKitchen, DROID-style, registered for `lerobot-eval`.

`--env.type=franka_kitchen` gives one kitchen sub-task per episode: the instruction as `task_description`, two fixed
external cameras (the kitchen model's `left_cap` / `right_cap`) as `observation.images.<camera>`, the 9 joint
positions (7 arm + 2 fingers) as `observation.state`, and success when that sub-task's joints reach
gymnasium-robotics' goal (its own completion test).

Actions are DROID's kind, not FrankaKitchen's 9 joint velocities: a 7-D end-effector command in [-1, 1] —
linear velocity (3, x `MAX_LINEAR` m/s), angular velocity (3, x `MAX_ANGULAR` rad/s) of the `end_effector` site in
the world frame, and the gripper (+1 opens, -1 closes) — turned into joint velocities by damped least squares on
the site's Jacobian, so a policy and the scripted expert (`kitchen_demos`) drive the arm the same way.

FrankaKitchen resets the robot to one fixed pose; this env adds seeded uniform noise (`init_noise` rad) to the
7 arm joints so the episodes differ (otherwise one memorized trajectory per task would score 100 %).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from lerobot.configs.types import PolicyFeature
from lerobot.envs.configs import EnvConfig

from .rendering import CameraRig, camera_env_features, vector_envs

# gymnasium-robotics' sub-task name -> instruction: the sub-tasks with a scripted expert (kitchen_demos). The
# microwave expert's grasp slips (the door stops at ~-0.35 rad of the -0.45 needed), so it is not in the defaults.
INSTRUCTIONS = {
    "light switch": "Turn on the light switch.",
    "slide cabinet": "Slide the cabinet door open.",
    "microwave": "Open the microwave door.",
    "bottom burner": "Turn the bottom burner knob on.",
}
CAMERAS = ("left_cap", "right_cap")
FPS = 12  # FrankaKitchen: 40 substeps of 2 ms, so 12.5 Hz
MAX_LINEAR = 0.5  # m/s at action 1
MAX_ANGULAR = 1.0  # rad/s at action 1
DAMPING = 0.05  # damped least squares: joint velocities stay bounded near singular poses
STATE_DIM, ACTION_DIM = 9, 7


def resolve_task(name: str) -> str:
    """`light switch` / `slide cabinet` / `microwave`; underscores or dashes for the spaces are accepted."""
    key = name.strip().replace("_", " ").replace("-", " ")
    if key not in INSTRUCTIONS:
        raise ValueError(f"Unknown FrankaKitchen sub-task {name!r}; expected one of {sorted(INSTRUCTIONS)}.")
    return key


class FrankaKitchenCamerasEnv(gym.Env):
    """One FrankaKitchen sub-task, seen by fixed external cameras, driven by end-effector velocity commands."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        task: str = "light switch",
        cameras: tuple[str, ...] = CAMERAS,
        image_size: int = 64,
        episode_length: int = 160,
        init_noise: float = 0.1,
        instruction: str | None = None,
    ):
        super().__init__()
        self.task = resolve_task(task)
        self.task_description = instruction if instruction is not None else INSTRUCTIONS[self.task]
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown or not cameras:
            raise ValueError(f"cameras={list(cameras)}: give one or more of {CAMERAS}.")
        self.cameras, self.image_size = tuple(cameras), image_size
        self.init_noise = init_noise
        self._max_episode_steps = episode_length
        self._env = None  # built lazily, inside the (async) worker that uses it
        self._renderer = None
        self._last_frames: dict[str, np.ndarray] | None = None
        self._steps = 0
        image = spaces.Box(0, 255, (image_size, image_size, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Dict({cam: image for cam in self.cameras}),
                "agent_pos": spaces.Box(-10.0, 10.0, (STATE_DIM,), dtype=np.float64),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32)

    def _ensure_env(self) -> None:
        if self._env is not None:
            return
        import mujoco
        from gymnasium_robotics.envs.franka_kitchen.kitchen_env import KitchenEnv

        self._env = KitchenEnv(tasks_to_complete=[self.task], terminate_on_tasks_completed=False)
        self.model, self.data = self._env.model, self._env.data
        self._ee = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
        self._renderer = CameraRig(self.model, self.data, self.cameras, self.image_size, self.image_size)

    def site_pose(self, name: str = "end_effector") -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of a site of the kitchen model."""
        import mujoco

        self._ensure_env()
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy()

    def joint_qpos(self, name: str) -> float:
        import mujoco

        self._ensure_env()
        return float(self.data.qpos[self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)]])

    def render_cameras(self) -> dict[str, np.ndarray]:
        """{camera: (image_size, image_size, 3) uint8}."""
        self._ensure_env()
        return self._renderer.render()

    def _observation(self) -> dict[str, Any]:
        self._last_frames = self.render_cameras()
        return {"pixels": self._last_frames, "agent_pos": self.data.qpos[:STATE_DIM].astype(np.float64)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        import mujoco

        self._ensure_env()
        super().reset(seed=seed)
        self._env.reset(seed=seed)
        noise = self.np_random.uniform(-self.init_noise, self.init_noise, 7)
        self.data.qpos[:7] += noise
        self.data.qvel[:] = 0
        mujoco.mj_forward(self.model, self.data)
        self._env.robot_env._get_obs()  # the joint-velocity controller integrates from the noised pose
        self._steps = 0
        return self._observation(), {"is_success": False}

    def joint_velocities(self, action: np.ndarray) -> np.ndarray:
        """The 7-D end-effector command -> FrankaKitchen's 9-D normalized joint-velocity action."""
        import mujoco

        twist = np.concatenate([action[:3] * MAX_LINEAR, action[3:6] * MAX_ANGULAR])
        jacp, jacr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self._ee)
        jac = np.vstack([jacp, jacr])[:, :7]
        qdot = jac.T @ np.linalg.solve(jac @ jac.T + DAMPING**2 * np.eye(6), twist)
        # FrankaKitchen scales its action by 2 rad/s (act_rng) and adds it to the joint positions it last observed
        return np.concatenate([np.clip(qdot / 2.0, -1.0, 1.0), [action[6], action[6]]])

    def step(self, action: np.ndarray):
        self._ensure_env()
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,):
            raise ValueError(
                f"Expected a (7,) end-effector action (linear xyz, angular xyz, gripper), got shape {action.shape}."
            )
        _, _, _, _, info = self._env.step(self.joint_velocities(np.clip(action, -1.0, 1.0)))
        self._steps += 1
        success = self.task in info["episode_task_completions"]
        truncated = self._steps >= self._max_episode_steps
        info = {"task": self.task, "is_success": success}
        return self._observation(), float(success), success, truncated, info

    def render(self) -> np.ndarray:
        """The first camera's view of the current state (the frame `lerobot-eval` writes into its videos)."""
        if self._last_frames is None:
            self._last_frames = self.render_cameras()
        return self._last_frames[self.cameras[0]]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._env is not None:
            self._env.close()
            self._env = None


@EnvConfig.register_subclass("franka_kitchen")
@dataclass
class FrankaKitchenEnvConfig(EnvConfig):
    """`lerobot-eval --env.type=franka_kitchen --env.task="light switch,slide cabinet,bottom burner" ...`.

    Attributes:
        task: Comma list of FrankaKitchen sub-tasks with an instruction (`INSTRUCTIONS`); each one task of one
            `kitchen` group in the eval report.
        fps: FrankaKitchen's control rate.
        episode_length: Steps before an episode is truncated.
        cameras: Fixed external cameras of the kitchen model, each becoming `observation.images.<camera>`.
        image_size: Square render size of every camera.
        init_noise: Half-width (rad) of the seeded uniform noise on the 7 arm joints at reset.
        instruction: Give the policy this instruction instead of each sub-task's own.
    """

    task: str | None = "light switch,slide cabinet,bottom burner"
    fps: int = FPS
    episode_length: int = 160
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    image_size: int = 64
    init_noise: float = 0.1
    instruction: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        self.features, self.features_map = camera_env_features(
            ACTION_DIM, STATE_DIM, self.cameras, (self.image_size,) * 2
        )

    @property
    def gym_kwargs(self) -> dict:
        return {
            "cameras": tuple(self.cameras),
            "image_size": self.image_size,
            "episode_length": self.episode_length,
            "init_noise": self.init_noise,
            "instruction": self.instruction,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        if not self.task:
            raise ValueError(f"--env.task is required: a comma list of {sorted(INSTRUCTIONS)}.")
        tasks = [resolve_task(t) for t in self.task.split(",") if t.strip()]
        return {"kitchen": vector_envs(lambda t: FrankaKitchenCamerasEnv(t, **self.gym_kwargs), tasks, n_envs,
                                       use_async_envs)}
