"""Scripted Franka experts for FrankaKitchen sub-tasks and their demonstrations as a DROID-style LeRobotDataset.

Each expert is a list of end-effector way-points placed relative to the sub-task's handle site (read from the
scene at reset), tracked closed-loop by a PI pose controller that emits the env's own 7-D action (linear and
angular velocity of the `end_effector` site, gripper): push the light switch's lever to the left, push the sliding
door's handle to the right, grasp the bottom burner's knob and twist the wrist. The microwave expert (grasp the
handle, pull it round the door's hinge) mostly fails — the grasp slips before the door is open far enough — so
it is not among the default sub-tasks.

Layout (`--env.type=franka_kitchen` gives the same): `observation.images.left_cap` / `.right_cap` at
`--image_size`, `observation.state` (9 joint positions), `action` (7-D end-effector command), the instruction as
`task`, 12 fps.

    python -m lerobot_discrete_policy.kitchen_demos --tasks "light switch,slide cabinet,bottom burner" \
        --episodes 20 --root data/kitchen
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from .datasets import demos_cli, write_expert_demonstrations
from .kitchen_env import ACTION_DIM, CAMERAS, FPS, INSTRUCTIONS, MAX_LINEAR, STATE_DIM, FrankaKitchenCamerasEnv
from .kitchen_env import resolve_task

DEFAULT_TASKS = ("light switch", "slide cabinet", "bottom burner")  # the microwave expert mostly fails
# The gripper's rotation at FrankaKitchen's reset pose: fingers pointing into the kitchen (+y), closing along x.
R_FORWARD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
# FrankaKitchen's position actuators lag: the arm moves ~1/4 of the commanded joint step per 80 ms, so the gain is
# set for the arm's real response (~8 % of the remaining error per step), not the command's.
GAIN = 12.0  # 1/s
MAX_SPEED = 0.5  # m/s commanded
INTEGRAL_GAIN = 20.0  # 1/s^2
OPEN, CLOSED = 1.0, -1.0


def rot_y(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class PoseController:
    """Proportional-integral pose control -> the env's (7,) action (velocities as fractions of the env's maxima).
    The integral term removes the steady sag of the gravity-loaded arm (FrankaKitchen's actuators hold a pose only
    with a standing joint error)."""

    def __init__(self, dt: float = 1.0 / 12.5):
        self.dt, self.integral = dt, np.zeros(3)

    def __call__(self, pos, rot, target_pos, target_rot, gripper: float) -> np.ndarray:
        error = target_pos - pos
        self.integral = np.clip(self.integral + error * self.dt, -0.05, 0.05)
        v = GAIN * error + INTEGRAL_GAIN * self.integral
        speed = np.linalg.norm(v)
        if speed > MAX_SPEED:
            v *= MAX_SPEED / speed
        w = GAIN * 0.5 * sum(np.cross(rot[:, i], target_rot[:, i]) for i in range(3))
        return np.clip(np.concatenate([v / MAX_LINEAR, w, [gripper]]), -1.0, 1.0)


def waypoints(env: FrankaKitchenCamerasEnv) -> list[tuple[np.ndarray, np.ndarray, float, int, float | None]]:
    """[(position, rotation, gripper, at most this many steps, done within this distance (None: all steps))] for
    the env's sub-task, placed from the scene at reset."""
    if env.task == "light switch":
        tip, _ = env.site_pose("light_site")  # the lever's tip; turning it on swings it to -x
        at = tip + [0.06, 0.02, 0.0]
        return [(at + [0, -0.15, 0], R_FORWARD, CLOSED, 40, 0.02), (at, R_FORWARD, CLOSED, 30, 0.015),
                (at + [-0.25, 0, 0], R_FORWARD, CLOSED, 60, 0.02)]  # fmt: skip
    if env.task == "slide cabinet":
        handle, _ = env.site_pose("slide_site")  # the door slides to +x
        at = handle + [-0.07, 0.0, 0.0]
        return [(at + [0, -0.15, 0], R_FORWARD, CLOSED, 40, 0.02), (at, R_FORWARD, CLOSED, 30, 0.015),
                (at + [0.3, 0, 0], R_FORWARD, CLOSED, 60, 0.02)]  # fmt: skip
    if env.task == "microwave":
        handle, _ = env.site_pose("microhandle_site")
        hinge = np.array([-1.128, 0.455, handle[2]])  # the door's hinge axis (vertical), from the kitchen model
        arm = handle - hinge
        out = [(handle + [0, -0.12, 0], R_FORWARD, OPEN, 40, 0.02), (handle, R_FORWARD, OPEN, 40, 0.006),
               (handle, R_FORWARD, CLOSED, 12, None)]  # fmt: skip
        for theta in np.linspace(0, -1.0, 21)[1:]:  # pull the handle round the hinge, turning the gripper with it
            out.append((hinge + rot_z(theta) @ arm, rot_z(theta) @ R_FORWARD, CLOSED, 6, 0.01))
        return out
    if env.task == "bottom burner":
        knob, _ = env.site_pose("knob2_site")  # a bar turned about -y; "on" is -0.88 rad
        out = [(knob + [0, -0.12, 0], R_FORWARD, OPEN, 40, 0.02), (knob + [0, -0.01, 0], R_FORWARD, OPEN, 40, 0.006),
               (knob + [0, -0.01, 0], R_FORWARD, CLOSED, 12, None)]  # fmt: skip
        for theta in np.linspace(0, 1.2, 13)[1:]:  # twist the wrist about +y, i.e. the knob about its -y axis
            out.append((knob + [0, -0.01, 0], rot_y(theta) @ R_FORWARD, CLOSED, 6, None))
        return out
    raise ValueError(f"No scripted expert for {env.task!r}.")


def expert_episode(env: FrankaKitchenCamerasEnv, seed: int) -> tuple[list[dict], bool]:
    """Runs the expert from `reset(seed)` until success or the env's episode length; frames and success."""
    obs, _ = env.reset(seed=seed)
    control = PoseController()
    frames, success = [], False
    for target_pos, target_rot, gripper, max_steps, tol in waypoints(env):
        for _ in range(max_steps):
            pos, rot = env.site_pose()
            if tol is not None and np.linalg.norm(target_pos - pos) < tol:
                break
            action = control(pos, rot, target_pos, target_rot, gripper).astype(np.float32)
            frames.append(_frame(obs) | {"action": action})
            obs, _, success, truncated, _ = env.step(action)
            if success or truncated:
                return frames, success
    return frames, success


def _frame(obs: dict) -> dict:
    frame = {f"observation.images.{cam}": img for cam, img in obs["pixels"].items()}
    frame["observation.state"] = obs["agent_pos"].astype(np.float32)
    return frame


def dataset_features(cameras: list[str], image_size: int) -> dict:
    image = {"dtype": "image", "shape": (image_size, image_size, 3), "names": ["height", "width", "channel"]}
    features = {f"observation.images.{cam}": image for cam in cameras}
    features["observation.state"] = {"dtype": "float32", "shape": (STATE_DIM,), "names": None}
    features["action"] = {"dtype": "float32", "shape": (ACTION_DIM,), "names": None}
    return features


def generate(
    tasks: list[str],
    episodes: int,
    root: Path,
    cameras: list[str] | None = None,
    image_size: int = 64,
    seed: int = 0,
    repo_id: str = "local/franka_kitchen",
    episode_length: int = 160,
) -> dict[str, float]:
    """Writes `episodes` successful expert episodes per sub-task; returns the expert's success rate per sub-task
    (over every episode tried)."""
    tasks = [resolve_task(t) for t in tasks]
    cameras = list(cameras or CAMERAS)

    def attempts(task_idx: int, task: str):
        env = FrankaKitchenCamerasEnv(task, tuple(cameras), image_size, episode_length)
        try:
            for tried in itertools.count():
                yield expert_episode(env, seed + 10_000 * task_idx + tried)
        finally:
            env.close()

    return write_expert_demonstrations(
        root, repo_id, FPS, dataset_features(cameras, image_size), {t: INSTRUCTIONS[t] for t in tasks}, attempts,
        episodes, max_tries_per_episode=3, robot_type="franka",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default=",".join(DEFAULT_TASKS), help="comma list of FrankaKitchen sub-tasks")
    parser.add_argument("--episodes", type=int, default=20, help="successful demonstrations per sub-task")
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--cameras", default=",".join(CAMERAS))
    parser.add_argument("--image_size", type=int, default=64)
    parser.add_argument("--episode_length", type=int, default=160)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repo_id", default="local/franka_kitchen")
    args = parser.parse_args()
    demos_cli(args.root, lambda: generate(
        [t for t in args.tasks.split(",") if t.strip()],
        args.episodes,
        args.root,
        [c.strip() for c in args.cameras.split(",") if c.strip()],
        args.image_size,
        args.seed,
        args.repo_id,
        args.episode_length,
    ))


if __name__ == "__main__":
    main()
