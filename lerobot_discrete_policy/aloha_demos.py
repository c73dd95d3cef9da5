"""Scripted bimanual ALOHA experts (gym-aloha ships none) and their demonstrations as a LeRobotDataset.

The expert is the one the ACT paper (Zhao et al., 2023) used for its simulated data: way-points for both grippers,
interpolated linearly, executed in gym-aloha's *end-effector* scene (mocap bodies drag the grippers). The joint
positions that scene reaches are then replayed as 14-D joint-position actions in gym-aloha's *joint* scene — the one
`lerobot-eval --env.type=aloha` / `aloha_cameras` run — and only episodes that succeed there (reward 4) are kept.

Layouts:
- `cameras` (default): what `--env.type=aloha_cameras` gives — `observation.images.<camera>` for each of
  `--cameras` at `--height x --width`, drawn by that env class; instruction = the task's sentence.
- `lerobot`: what LeRobot's `--env.type=aloha` gives — `observation.images.top` (gym-aloha renders it at 480x640;
  stored downsampled to `--height x --width` with the resize the policy applies, `--policy.resize_images_to`), and
  gym-aloha's task name (`transfer_cube`, `insertion`) as the instruction, since that env passes it as the task.
Both record `observation.state` (14-D joint positions + normalized grippers) and `action` (14-D), at 50 fps.

    python -m lerobot_discrete_policy.aloha_demos --tasks transfer_cube,insertion --episodes 25 --root data/aloha
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from .aloha_env import CAMERAS, FOUR_CAMERAS, FPS, INSTRUCTIONS, SUCCESS_REWARD, AlohaCamerasEnv, make_dm_env
from .aloha_env import resolve_task
from .datasets import demos_cli, resize_frame, write_expert_demonstrations

EPISODE_LENGTH = 400  # ACT's simulated episodes; LeRobot's aloha env truncates at 400 too
LAYOUTS = ("cameras", "lerobot")
LEROBOT_HEIGHT, LEROBOT_WIDTH = 480, 640  # gym-aloha's render size


def quat_mul(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = q
    w2, x2, y2, z2 = r
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])  # fmt: skip


def axis_angle_quat(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    half = np.deg2rad(degrees) / 2
    return np.concatenate([[np.cos(half)], np.sin(half) * np.asarray(axis, dtype=float)])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotates vector `v` by unit quaternion `q` (w, x, y, z)."""
    return quat_mul(quat_mul(q, np.concatenate([[0.0], v])), q * [1, -1, -1, -1])[1:]


class WaypointExpert:
    """Both grippers follow time-stamped way-points `{t, xyz, quat, gripper}` (gripper 1 = open), interpolated
    linearly; `action(t)` is the 16-D end-effector action of gym-aloha's mocap scene. A way-point's `xyz` is the
    point between the fingertips, `TCP_OFFSET` ahead of the gripper link along its x axis; the mocap body drags
    the gripper link, so the action holds the link's position."""

    def __init__(self, left: list[dict], right: list[dict]):
        self.left, self.right = left, right

    @staticmethod
    def _interpolate(waypoints: list[dict], t: int) -> np.ndarray:
        a = b = waypoints[-1]
        for a, b in zip(waypoints, waypoints[1:]):
            if a["t"] <= t <= b["t"]:
                break
        f = 1.0 if b is a or t > b["t"] else (t - a["t"]) / (b["t"] - a["t"])
        xyz = a["xyz"] + f * (b["xyz"] - a["xyz"])
        quat = a["quat"] + f * (b["quat"] - a["quat"])
        quat = quat / np.linalg.norm(quat)
        link = xyz - quat_rotate(quat, np.array([TCP_OFFSET, 0.0, 0.0]))
        return np.concatenate([link, quat, [a["gripper"] + f * (b["gripper"] - a["gripper"])]])

    def action(self, t: int) -> np.ndarray:
        return np.concatenate([self._interpolate(self.left, t), self._interpolate(self.right, t)])


TCP_OFFSET = 0.1
PITCH_DOWN = axis_angle_quat((0, 1, 0), 60)  # fingers 60 degrees down, for grasping from above


def _wp(t: int, xyz, quat, gripper: float) -> dict:
    return {"t": t, "xyz": np.asarray(xyz, dtype=float), "quat": np.asarray(quat, dtype=float), "gripper": gripper}


def transfer_cube_expert(left_pose: np.ndarray, right_pose: np.ndarray, cube_xyz: np.ndarray) -> WaypointExpert:
    """Right gripper picks the cube, meets the left one mid-air, which takes it (ACT's `PickAndTransferPolicy`).
    Poses are (7,) xyz + (w, x, y, z) of each gripper; rotations are about the gripper's own axes (x: along the
    fingers, y: the pitch axis)."""
    pick = quat_mul(right_pose[3:], PITCH_DOWN)
    meet_left = quat_mul(left_pose[3:], axis_angle_quat((1, 0, 0), 90))
    meet = np.array([0.0, 0.5, 0.25])
    left = [
        _wp(0, left_pose[:3], left_pose[3:], 0),
        _wp(100, meet + [-0.1, 0, -0.02], meet_left, 1),  # approach the meeting point, open
        _wp(260, meet + [0.02, 0, -0.02], meet_left, 1),  # move onto the cube
        _wp(310, meet + [0.02, 0, -0.02], meet_left, 0),  # close
        _wp(360, meet + [-0.1, 0, -0.02], left_pose[3:], 0),  # pull away with it
        _wp(400, meet + [-0.1, 0, -0.02], left_pose[3:], 0),
    ]
    right = [
        _wp(0, right_pose[:3], right_pose[3:], 0),
        _wp(90, cube_xyz + [0, 0, 0.08], pick, 1),  # above the cube, open
        _wp(130, cube_xyz + [0, 0, -0.015], pick, 1),  # down
        _wp(170, cube_xyz + [0, 0, -0.015], pick, 0),  # close
        _wp(200, meet + [0.05, 0, 0], pick, 0),  # lift towards the meeting point
        _wp(220, meet, pick, 0),
        _wp(310, meet, pick, 1),  # let go once the left gripper holds it
        _wp(360, meet + [0.1, 0, 0], pick, 1),
        _wp(400, meet + [0.2, 0, 0], pick, 1),
    ]
    return WaypointExpert(left, right)


def insertion_expert(
    left_pose: np.ndarray,
    right_pose: np.ndarray,
    peg_xyz: np.ndarray,
    socket_xyz: np.ndarray,
    right_shift: np.ndarray | None = None,
) -> WaypointExpert:
    """Left gripper takes the socket, right the peg; both meet and the peg goes in (ACT's `InsertionPolicy`).
    `right_shift` moves the right gripper's way-points after the lift (the correction `expert_joint_actions`
    learns from replaying the episode: where the peg really sits in the grasp)."""
    shift = np.zeros(3) if right_shift is None else np.asarray(right_shift, dtype=float)
    pick_right = quat_mul(right_pose[3:], PITCH_DOWN)
    pick_left = quat_mul(left_pose[3:], PITCH_DOWN)
    meet = np.array([0.0, 0.5, 0.15])
    lift_right = 0.00715
    left = [
        _wp(0, left_pose[:3], left_pose[3:], 0),
        _wp(120, socket_xyz + [0, 0, 0.08], pick_left, 1),
        _wp(170, socket_xyz + [0, 0, -0.03], pick_left, 1),
        _wp(220, socket_xyz + [0, 0, -0.03], pick_left, 0),
        _wp(285, meet + [-0.1, 0, 0], pick_left, 0),
        _wp(340, meet + [-0.05, 0, 0], pick_left, 0),  # insertion
        _wp(400, meet + [-0.05, 0, 0], pick_left, 0),
    ]
    right = [
        _wp(0, right_pose[:3], right_pose[3:], 0),
        _wp(120, peg_xyz + [0, 0, 0.08], pick_right, 1),
        _wp(170, peg_xyz + [0, 0, -0.03], pick_right, 1),
        _wp(220, peg_xyz + [0, 0, -0.03], pick_right, 0),
        _wp(285, meet + [0.1, 0, lift_right] + shift, pick_right, 0),
        _wp(340, meet + [0.05, 0, lift_right] + shift, pick_right, 0),  # insertion
        _wp(400, meet + [0.05, 0, lift_right] + shift, pick_right, 0),
    ]
    return WaypointExpert(left, right)


def object_poses(task: str, seed: int) -> np.ndarray:
    """The object poses gym-aloha's env gives `reset(seed)`: (7,) cube, or (14,) peg + socket."""
    from gym_aloha.utils import sample_box_pose, sample_insertion_pose

    return sample_box_pose(seed) if task == "transfer_cube" else np.concatenate(sample_insertion_pose(seed))


def expert_joint_actions(
    task: str, seed: int, episode_length: int = EPISODE_LENGTH, right_shift: np.ndarray | None = None
) -> np.ndarray:
    """Runs the way-point expert in the end-effector scene from `reset(seed)`'s object poses; returns the
    `(episode_length, 14)` joint-position actions (joint positions reached after each step + gripper commands)."""
    env = make_dm_env(task, end_effector=True)
    env.reset()
    physics = env.physics
    physics.data.qpos[16:] = object_poses(task, seed)  # the EE scene samples unseeded poses; use the seeded ones
    for i, side in enumerate(("left", "right")):  # start each mocap body where its gripper is
        physics.data.mocap_pos[i] = physics.named.data.xpos[f"vx300s_{side}/gripper_link"]
        physics.data.mocap_quat[i] = physics.named.data.xquat[f"vx300s_{side}/gripper_link"]
    physics.forward()
    left_pose, right_pose = (
        np.concatenate([p + quat_rotate(q, np.array([TCP_OFFSET, 0.0, 0.0])), q])
        for p, q in zip(physics.data.mocap_pos.copy(), physics.data.mocap_quat.copy())
    )
    objects = physics.data.qpos[16:].copy()
    if task == "transfer_cube":
        expert = transfer_cube_expert(left_pose, right_pose, objects[:3])
    else:
        expert = insertion_expert(left_pose, right_pose, objects[:3], objects[7:10], right_shift)
    actions = np.empty((episode_length, 14))
    for t in range(episode_length):
        ee = expert.action(t)
        ts = env.step(ee)
        qpos = ts.observation["qpos"]
        actions[t] = np.concatenate([qpos[:6], [ee[7]], qpos[7:13], [ee[15]]])
    return actions


PEG_IN_SOCKET = np.array([0.095, 0.0, 0.0])  # peg centre - socket centre when the peg's end presses on the pin


def expert_actions(task: str, seed: int, episode_length: int = EPISODE_LENGTH, passes: int = 4) -> np.ndarray:
    """The expert's joint actions for `reset(seed)`. For insertion the joint scene lags the end-effector scene by
    a few centimetres under load, enough to miss the socket: replay the actions (nothing rendered), measure where
    the peg ended up against the socket, shift the right gripper's final way-points by that error, repeat."""
    shift = np.zeros(3)
    actions = expert_joint_actions(task, seed, episode_length, shift)
    if task != "insertion":
        return actions
    env = AlohaCamerasEnv(task, ("top",), 8, 8)
    try:
        for _ in range(passes - 1):
            env.reset(seed=seed)
            rewards = [env.step(a)[1] for a in actions]
            if max(rewards) == SUCCESS_REWARD:
                break
            qpos = env.physics.data.qpos
            shift += qpos[23:26] + PEG_IN_SOCKET - qpos[16:19]
            actions = expert_joint_actions(task, seed, episode_length, shift)
    finally:
        env.close()
    return actions


def replay(
    env: AlohaCamerasEnv, actions: np.ndarray, seed: int, layout: str, height: int, width: int
) -> tuple[list[dict], bool]:
    """Replays joint `actions` in the joint scene from `reset(seed)`; returns the frames and whether it succeeded
    (reward 4 at some step; the episode runs on to the end either way, as under `lerobot-eval`)."""
    obs, _ = env.reset(seed=seed)
    frames, success = [], False
    for action in actions:
        frames.append({**_frame(env, obs, layout, height, width), "action": action.astype(np.float32)})
        obs, reward, _, _, _ = env.step(action)
        success = success or reward == SUCCESS_REWARD
    return frames, success


def _frame(env: AlohaCamerasEnv, obs: dict, layout: str, height: int, width: int) -> dict:
    if layout == "lerobot":
        top = env.physics.render(height=LEROBOT_HEIGHT, width=LEROBOT_WIDTH, camera_id="top")
        frame = {"observation.images.top": resize_frame(top, (height, width))}
    else:
        frame = {f"observation.images.{cam}": img for cam, img in obs["pixels"].items()}
    frame["observation.state"] = obs["agent_pos"].astype(np.float32)
    return frame


def dataset_features(layout: str, cameras: list[str], height: int, width: int) -> dict:
    image = {"dtype": "image", "shape": (height, width, 3), "names": ["height", "width", "channel"]}
    keys = ["top"] if layout == "lerobot" else cameras
    features = {f"observation.images.{cam}": image for cam in keys}
    features["observation.state"] = {"dtype": "float32", "shape": (14,), "names": None}
    features["action"] = {"dtype": "float32", "shape": (14,), "names": None}
    return features


def generate(
    tasks: list[str],
    episodes: int,
    root: Path,
    layout: str = "cameras",
    cameras: list[str] | None = None,
    height: int = 48,
    width: int = 64,
    seed: int = 0,
    repo_id: str = "local/aloha",
    episode_length: int = EPISODE_LENGTH,
) -> dict[str, float]:
    """Writes `episodes` successful expert episodes per task; returns the expert's success rate per task (over
    every episode tried, failures included)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout={layout!r} must be one of {LAYOUTS}.")
    tasks = [resolve_task(t) for t in tasks]
    cameras = list(cameras or FOUR_CAMERAS)

    def attempts(task_idx: int, task: str):
        env = AlohaCamerasEnv(task, tuple(cameras) if layout == "cameras" else ("top",), height, width)
        try:
            for tried in itertools.count():
                ep_seed = seed + 10_000 * task_idx + tried
                yield replay(env, expert_actions(task, ep_seed, episode_length), ep_seed, layout, height, width)
        finally:
            env.close()

    instructions = {task: task if layout == "lerobot" else INSTRUCTIONS[task] for task in tasks}
    features = dataset_features(layout, cameras, height, width)
    return write_expert_demonstrations(
        root, repo_id, FPS, features, instructions, attempts, episodes, max_tries_per_episode=3, robot_type="aloha"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default="transfer_cube,insertion", help="comma list of gym-aloha tasks")
    parser.add_argument("--episodes", type=int, default=25, help="successful demonstrations per task")
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--layout", choices=LAYOUTS, default="cameras")
    parser.add_argument("--cameras", default=",".join(FOUR_CAMERAS), help=f"cameras of the 'cameras' layout {CAMERAS}")
    parser.add_argument("--height", type=int, default=48)
    parser.add_argument("--width", type=int, default=64)
    parser.add_argument("--episode_length", type=int, default=EPISODE_LENGTH)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repo_id", default="local/aloha")
    args = parser.parse_args()
    demos_cli(args.root, lambda: generate(
        [t.strip() for t in args.tasks.split(",") if t.strip()],
        args.episodes,
        args.root,
        args.layout,
        [c.strip() for c in args.cameras.split(",") if c.strip()],
        args.height,
        args.width,
        args.seed,
        args.repo_id,
        args.episode_length,
    ))


if __name__ == "__main__":
    main()
