"""Scripted bimanual ALOHA experts (gym-aloha ships none) and their demonstrations as a LeRobotDataset.

The experts follow the ACT paper's (Zhao et al., 2023) way-points for both grippers, interpolated linearly, and
produce 14-D joint-position actions for gym-aloha's *joint* scene — the one `lerobot-eval --env.type=aloha` /
`aloha_cameras` run; only episodes that succeed there (reward 4) are kept.
- `transfer_cube`: the way-points run in gym-aloha's *end-effector* scene (mocap bodies drag the grippers) and the
  joint positions it reaches are replayed in the joint scene.
- `insertion`: that replay lags by centimetres once both arms carry their object, and the grasped peg and socket pivot
  in the weak grippers, so the expert runs closed-loop in the joint scene itself: damped-least-squares inverse
  kinematics tracks the way-points, and for the insertion the right gripper is steered each step so that the peg's
  tip meets the socket's mouth along the socket's axis (from the simulator's object poses, as ACT's expert reads them).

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


# Resting heights of the insertion objects' centres (gym-aloha spawns them at z = 0.05 and they fall): the peg is a
# 2 cm box, the socket's bottom plate sits 2 cm below its centre.
PEG_REST_Z, SOCKET_REST_Z = 0.01, 0.022
# Each gripper closes this far from its object's centre along x (towards the other arm's side for the peg, away
# from it for the socket): with the 60-degree pitch the fingertips otherwise close on the near end, and the object
# pivots in the weak grasp under gravity. Measured from the finger contacts: these put them within ~1 cm of centre.
PEG_GRASP_DX, SOCKET_GRASP_DX = 0.05, -0.04


def insertion_expert(
    left_pose: np.ndarray, right_pose: np.ndarray, peg_xyz: np.ndarray, socket_xyz: np.ndarray
) -> WaypointExpert:
    """Left gripper takes the socket, right the peg, both lift to meet (ACT's `InsertionPolicy`); after `T_SERVO`
    `insertion_servo` steers the right gripper, so its way-points after the lift only say where to start from."""
    pick_right = quat_mul(right_pose[3:], PITCH_DOWN)
    pick_left = quat_mul(left_pose[3:], PITCH_DOWN)
    peg = np.array([peg_xyz[0] + PEG_GRASP_DX, peg_xyz[1], PEG_REST_Z])
    socket = np.array([socket_xyz[0] + SOCKET_GRASP_DX, socket_xyz[1], SOCKET_REST_Z])
    meet = np.array([0.0, 0.5, 0.15])
    above = np.array([0.0, 0.0, 0.11])
    left = [
        _wp(0, left_pose[:3], left_pose[3:], 0),
        _wp(120, socket + above, pick_left, 1),
        _wp(170, socket, pick_left, 1),
        _wp(220, socket, pick_left, 0),
        _wp(285, meet + [-0.1, 0, 0], pick_left, 0),
        _wp(340, meet + [-0.05, 0, 0], pick_left, 0),
        _wp(400, meet + [-0.05, 0, 0], pick_left, 0),
    ]
    right = [
        _wp(0, right_pose[:3], right_pose[3:], 0),
        _wp(120, peg + above, pick_right, 1),
        _wp(170, peg, pick_right, 1),
        _wp(220, peg, pick_right, 0),
        _wp(285, meet + [0.1, 0, 0], pick_right, 0),
        _wp(400, meet + [0.1, 0, 0], pick_right, 0),
    ]
    return WaypointExpert(left, right)


def tcp_pose(link_xyz: np.ndarray, link_quat: np.ndarray) -> np.ndarray:
    """(7,) pose of the point between the fingertips, `TCP_OFFSET` ahead of the gripper link, as way-points use."""
    return np.concatenate([link_xyz + quat_rotate(link_quat, np.array([TCP_OFFSET, 0.0, 0.0])), link_quat])


def transfer_cube_actions(seed: int, episode_length: int = EPISODE_LENGTH) -> np.ndarray:
    """Runs the `transfer_cube` way-point expert in the end-effector scene from `reset(seed)`'s cube pose; returns
    the `(episode_length, 14)` joint-position actions (joint positions reached after each step + gripper commands)."""
    from gym_aloha.utils import sample_box_pose

    env = make_dm_env("transfer_cube", end_effector=True)
    env.reset()
    physics = env.physics
    physics.data.qpos[16:] = sample_box_pose(seed)  # the EE scene samples an unseeded pose; use the seeded one
    for i, side in enumerate(("left", "right")):  # start each mocap body where its gripper is
        physics.data.mocap_pos[i] = physics.named.data.xpos[f"vx300s_{side}/gripper_link"]
        physics.data.mocap_quat[i] = physics.named.data.xquat[f"vx300s_{side}/gripper_link"]
    physics.forward()
    left_pose, right_pose = (tcp_pose(p, q) for p, q in zip(physics.data.mocap_pos, physics.data.mocap_quat))
    expert = transfer_cube_expert(left_pose, right_pose, physics.data.qpos[16:19].copy())
    actions = np.empty((episode_length, 14))
    for t in range(episode_length):
        ee = expert.action(t)
        ts = env.step(ee)
        qpos = ts.observation["qpos"]
        actions[t] = np.concatenate([qpos[:6], [ee[7]], qpos[7:13], [ee[15]]])
    return actions


ARM_QPOS = {"left": slice(0, 6), "right": slice(8, 14)}  # each arm's 6 joints in the joint scene's qpos / dofs
IK_GAIN = 0.5  # of the joint step per control step; 1.0 oscillates against the actuators' lag (insertion 2/10 vs 26/30)
IK_MAX_LEAD = 0.15  # rad a command may lead the measured joint (no wind-up while a contact blocks the arm)
IK_MAX_STEP = 0.01  # m of position error acted on per step
IK_DAMPING, IK_ROTATION_WEIGHT = 1e-3, 0.3
PEG_HALF_LENGTH = SOCKET_HALF_LENGTH = 0.06
T_SERVO, T_INSERT_START, T_INSERT_END = 285, 320, 380  # servo on; tip held 8 cm before the mouth until the push
INSERT_FROM, INSERT_TO = 0.08, -0.025  # m of the peg's tip beyond the socket's mouth (the pin starts 2 cm inside)


def _link_pose(physics, side: str) -> tuple[np.ndarray, np.ndarray]:
    named = physics.named.data
    return named.xpos[f"vx300s_{side}/gripper_link"].copy(), named.xquat[f"vx300s_{side}/gripper_link"].copy()


def ik_step(physics, side: str, xyz: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Joint step (6,) of one arm towards gripper-link pose `xyz`, `quat` (w, x, y, z): damped least squares on the
    link's Jacobian."""
    import mujoco

    model, data = physics.model.ptr, physics.data.ptr
    pos, cur = _link_pose(physics, side)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, jacr, pos, physics.model.name2id(f"vx300s_{side}/gripper_link", "body"))
    cols = ARM_QPOS[side]
    jac = np.vstack([jacp[:, cols], IK_ROTATION_WEIGHT * jacr[:, cols]])
    dp = xyz - pos
    dp *= min(1.0, IK_MAX_STEP / max(np.linalg.norm(dp), 1e-12))
    rot = quat_mul(quat, cur * [1, -1, -1, -1])
    rot = 2 * (rot[1:] if rot[0] >= 0 else -rot[1:])
    err = np.concatenate([dp, IK_ROTATION_WEIGHT * rot])
    return jac.T @ np.linalg.solve(jac @ jac.T + IK_DAMPING * np.eye(6), err)


def insertion_servo(physics, t: int, right_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The right gripper-link target that moves the peg's tip to the point `d` beyond the socket's mouth along the
    socket's axis, `d` going from `INSERT_FROM` to `INSERT_TO`: (xyz, quat), from the objects' poses now."""
    qpos = physics.data.qpos
    socket_axis = quat_rotate(qpos[26:30], np.array([1.0, 0.0, 0.0]))
    tip = qpos[16:19] - PEG_HALF_LENGTH * quat_rotate(qpos[19:23], np.array([1.0, 0.0, 0.0]))
    f = float(np.clip((t - T_INSERT_START) / (T_INSERT_END - T_INSERT_START), 0.0, 1.0))
    want = qpos[23:26] + socket_axis * (SOCKET_HALF_LENGTH + INSERT_FROM + f * (INSERT_TO - INSERT_FROM))
    link, _ = _link_pose(physics, "right")
    return link + (want - tip), right_quat


def insertion_actions(seed: int, episode_length: int = EPISODE_LENGTH) -> np.ndarray:
    """The closed-loop insertion expert from `reset(seed)` in the joint scene: `(episode_length, 14)` actions."""
    env = AlohaCamerasEnv("insertion", ("top",), 8, 8)
    try:
        env.reset(seed=seed)
        physics = env.physics
        qpos = physics.data.qpos
        poses = (tcp_pose(*_link_pose(physics, side)) for side in ("left", "right"))
        expert = insertion_expert(*poses, qpos[16:19].copy(), qpos[23:26].copy())
        command = np.concatenate([qpos[0:6], [0.0], qpos[8:14], [0.0]])
        actions = np.empty((episode_length, 14))
        for t in range(episode_length):
            ee = expert.action(t)
            targets = {"left": (ee[0:3], ee[3:7]), "right": (ee[8:11], ee[11:15])}
            if t >= T_SERVO:
                targets["right"] = insertion_servo(physics, t, ee[11:15])
            for offset, side in ((0, "left"), (7, "right")):
                measured = qpos[ARM_QPOS[side]]
                lead = command[offset : offset + 6] + IK_GAIN * ik_step(physics, side, *targets[side]) - measured
                command[offset : offset + 6] = measured + np.clip(lead, -IK_MAX_LEAD, IK_MAX_LEAD)
            command[6], command[13] = ee[7], ee[15]
            actions[t] = command
            env.step(command)
        return actions
    finally:
        env.close()


def expert_actions(task: str, seed: int, episode_length: int = EPISODE_LENGTH) -> np.ndarray:
    """The expert's `(episode_length, 14)` joint-position actions for `reset(seed)` of the joint scene."""
    if task == "insertion":
        return insertion_actions(seed, episode_length)
    return transfer_cube_actions(seed, episode_length)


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
