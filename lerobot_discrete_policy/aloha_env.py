"""Bimanual ALOHA (gym-aloha's simulated ViperX pair) seen by any of its cameras, registered for `lerobot-eval`.

`--env.type=aloha_cameras` runs gym-aloha's own MuJoCo scene, joint-position task and success signal (reward 4 of
4), and gives a policy what `aloha_demos --layout cameras` records: `observation.images.<camera>` for each of
`cameras` at `observation_height x observation_width`, `observation.state` (14-D: per arm 6 joint positions + the
normalized gripper), the instruction as `task_description`, and the 14-D joint-position action.

Why not only LeRobot's `--env.type=aloha`: gym-aloha draws three 480x640 views through dm_control on every step
(~280 ms per step here, ~2 min per 400-step episode) and gives one of them; this env draws only the cameras asked for,
with one `CameraRig` (`rendering.py`), so a four-camera rig at 48x64 steps in ~30 ms. Both
envs share the physics, so a checkpoint trained on the `lerobot` layout of `aloha_demos` runs under either.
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

# gym-aloha's task name (what LeRobot's `--env.type=aloha` passes a policy as its task) -> instruction.
INSTRUCTIONS = {
    "transfer_cube": "Pick up the red cube with the right arm and hand it over to the left arm.",
    "insertion": "Pick up the socket with the left arm and the peg with the right arm, then insert the peg into the socket.",
}
# gym-aloha's gym ids, as `--env.task` of LeRobot's aloha env names them.
GYM_IDS = {"AlohaTransferCube-v0": "transfer_cube", "AlohaInsertion-v0": "insertion"}
CAMERAS = ("top", "angle", "front_close", "left_pillar", "right_pillar", "left_wrist", "right_wrist")
FOUR_CAMERAS = ("top", "angle", "left_wrist", "right_wrist")  # high, low and both wrists, like the real rig
FPS = 50  # gym-aloha's DT = 0.02 s
SUCCESS_REWARD = 4  # gym-aloha: transfer_cube "left gripper holds the cube off the table"; insertion "peg touches pin"


def resolve_task(name: str) -> str:
    """`transfer_cube` / `insertion`, or their gym ids (`AlohaTransferCube-v0`, with or without `gym_aloha/`)."""
    key = name.split("/")[-1]
    key = GYM_IDS.get(key, key)
    if key not in INSTRUCTIONS:
        raise ValueError(f"Unknown ALOHA task {name!r}; expected one of {sorted(INSTRUCTIONS)} or {sorted(GYM_IDS)}.")
    return key


def _stateless_task(task: str, end_effector: bool = False):
    """gym-aloha's dm_control task for `task`, without its three 480x640 renders per observation."""
    from gym_aloha.tasks import sim, sim_end_effector

    base = {
        (False, "transfer_cube"): sim.TransferCubeTask,
        (False, "insertion"): sim.InsertionTask,
        (True, "transfer_cube"): sim_end_effector.TransferCubeEndEffectorTask,
        (True, "insertion"): sim_end_effector.InsertionEndEffectorTask,
    }[(end_effector, task)]

    class Stateless(base):
        def get_observation(self, physics):
            obs = {"qpos": self.get_qpos(physics), "env_state": self.get_env_state(physics)}
            if end_effector:
                obs["mocap_pose_left"] = np.concatenate([physics.data.mocap_pos[0], physics.data.mocap_quat[0]])
                obs["mocap_pose_right"] = np.concatenate([physics.data.mocap_pos[1], physics.data.mocap_quat[1]])
            return obs

    return Stateless()


def make_dm_env(task: str, end_effector: bool = False):
    """gym-aloha's dm_control environment for `task` (joint-position control, or mocap end-effector control with
    `end_effector`), stepping at 50 Hz; it renders nothing."""
    from dm_control import mujoco as dm_mujoco
    from dm_control.rl import control
    from gym_aloha.constants import ASSETS_DIR, DT

    prefix = "bimanual_viperx_end_effector_" if end_effector else "bimanual_viperx_"
    physics = dm_mujoco.Physics.from_xml_path(str(ASSETS_DIR / f"{prefix}{task}.xml"))
    if end_effector:
        # The XML's welds give no relpose, so MuJoCo >= 2.3 locks the mocap-gripper pose of qpos0 (0.135 m off,
        # the right one turned 180 degrees): weld each gripper onto its mocap body exactly instead, so a mocap pose
        # is the gripper's pose.
        physics.model.eq_data[:, 3:10] = [0, 0, 0, 1, 0, 0, 0]
    return control.Environment(
        physics, _stateless_task(task, end_effector), float("inf"), control_timestep=DT, flat_observation=False
    )


class AlohaCamerasEnv(gym.Env):
    """One gym-aloha task with its initial object poses seeded as gym-aloha seeds them, seen by `cameras`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        task: str = "transfer_cube",
        cameras: tuple[str, ...] = FOUR_CAMERAS,
        observation_height: int = 48,
        observation_width: int = 64,
        episode_length: int = 400,
        instruction: str | None = None,
    ):
        super().__init__()
        self.task = resolve_task(task)
        self.task_description = instruction if instruction is not None else INSTRUCTIONS[self.task]
        self.cameras = tuple(cameras)
        if not self.cameras:
            raise ValueError("cameras is empty: ALOHA has no object state to observe instead; give at least one.")
        unknown = [c for c in self.cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"cameras={list(cameras)}: each must be one of {CAMERAS}.")
        self.height, self.width = observation_height, observation_width
        self._max_episode_steps = episode_length
        self._env = None  # built lazily, inside the (async) worker that uses it
        self._rig: CameraRig | None = None
        self._last_frames: dict[str, np.ndarray] | None = None
        self._steps = 0
        image = spaces.Box(0, 255, (self.height, self.width, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Dict({cam: image for cam in self.cameras}),
                "agent_pos": spaces.Box(-1000.0, 1000.0, (14,), dtype=np.float64),
            }
        )
        self.action_space = spaces.Box(-np.inf, np.inf, (14,), dtype=np.float32)

    def _ensure_env(self) -> None:
        if self._env is None:
            self._env = make_dm_env(self.task)
            physics = self._env.physics
            self._rig = CameraRig(physics.model.ptr, physics.data.ptr, self.cameras, self.height, self.width)

    @property
    def physics(self):
        self._ensure_env()
        return self._env.physics

    def _observation(self, qpos: np.ndarray) -> dict[str, Any]:
        self._last_frames = self._rig.render()
        return {"pixels": self._last_frames, "agent_pos": np.asarray(qpos, dtype=np.float64)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        from gym_aloha.tasks.sim import BOX_POSE
        from gym_aloha.utils import sample_box_pose, sample_insertion_pose

        self._ensure_env()
        super().reset(seed=seed)
        # gym-aloha's joint tasks read the object poses from this module global at reset, as its own env sets it.
        if self.task == "transfer_cube":
            BOX_POSE[0] = sample_box_pose(seed)
        else:
            BOX_POSE[0] = np.concatenate(sample_insertion_pose(seed))
        ts = self._env.reset()
        self._steps = 0
        return self._observation(ts.observation["qpos"]), {"is_success": False}

    def step(self, action: np.ndarray):
        self._ensure_env()
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (14,):
            raise ValueError(f"Expected a (14,) ALOHA joint-position action, got shape {action.shape}.")
        ts = self._env.step(action)
        self._steps += 1
        success = bool(ts.reward == SUCCESS_REWARD)
        truncated = self._steps >= self._max_episode_steps
        info = {"task": self.task, "is_success": success, "reward": float(ts.reward)}
        return self._observation(ts.observation["qpos"]), float(ts.reward), success, truncated, info

    def render(self) -> np.ndarray:
        """The first camera's view of the current state (the frame `lerobot-eval` writes into its videos)."""
        self._ensure_env()
        if self._last_frames is None:
            self._last_frames = self._rig.render()
        return self._last_frames[self.cameras[0]]

    def close(self) -> None:
        if self._rig is not None:
            self._rig.close()
            self._rig = None
        self._env = None


@EnvConfig.register_subclass("aloha_cameras")
@dataclass
class AlohaCamerasEnvConfig(EnvConfig):
    """`lerobot-eval --env.type=aloha_cameras --env.task=transfer_cube,insertion ...`.

    Attributes:
        task: Comma list of gym-aloha tasks (`transfer_cube`, `insertion`, or their gym ids); each is one task of
            one `aloha` group in the eval report.
        fps: gym-aloha's control rate.
        episode_length: Steps before an episode is truncated (LeRobot's aloha env: 400).
        cameras: Cameras of gym-aloha's scene, each becoming `observation.images.<camera>`; the default is a
            four-camera rig (top, angle, both wrists).
        observation_height: Render height of every camera.
        observation_width: Render width of every camera.
        instruction: Give the policy this instruction instead of each task's own.
    """

    task: str | None = "transfer_cube,insertion"
    fps: int = FPS
    episode_length: int = 400
    cameras: list[str] = field(default_factory=lambda: list(FOUR_CAMERAS))
    observation_height: int = 48
    observation_width: int = 64
    instruction: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        self.features, self.features_map = camera_env_features(
            14, 14, self.cameras, (self.observation_height, self.observation_width)
        )

    @property
    def gym_kwargs(self) -> dict:
        return {
            "cameras": tuple(self.cameras),
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "episode_length": self.episode_length,
            "instruction": self.instruction,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        if not self.task:
            raise ValueError("--env.task is required: a comma list of gym-aloha tasks (transfer_cube, insertion).")
        tasks = [resolve_task(t.strip()) for t in self.task.split(",") if t.strip()]
        return {"aloha": vector_envs(lambda t: AlohaCamerasEnv(t, **self.gym_kwargs), tasks, n_envs, use_async_envs)}
