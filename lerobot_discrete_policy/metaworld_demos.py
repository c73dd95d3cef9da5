"""MetaWorld scripted-expert demonstrations written as a LeRobotDataset.

Two layouts:
- `lerobot` (default): what `lerobot-eval --env.type=metaworld` gives a policy — `observation.image` from camera
  `corner2` (flipped like LeRobot's env), rendered at LeRobot's 480x480 and downsampled to `--image_size` with the
  same antialiased bilinear resize the policy applies to eval frames (`--policy.resize_images_to`).
- `cameras`: what `--env.type=metaworld_cameras` (this plugin) gives — `observation.images.<camera>` for each of
  `--cameras`, rendered at `--image_size` by that very env class, so training and eval frames are identical.
- `state`: no images (the benchmarks' Tier S; nothing is rendered), for `--env.type=metaworld_cameras
  --env.cameras=[]`.
All record `observation.state` (hand xyz + gripper; with `--full_state` the whole 39-D MetaWorld observation, for
policies that read only `observation.state`), `action` (4-D), LeRobot's instruction string as `task`, fps 80, and
`observation.environment_state` (39-D MetaWorld state) unless `--no_environment_state` (LeRobot's own env does not
provide it).

`--expert_noise SIGMA` writes DART-style demonstrations (Laskey et al., 2017): the expert's hand displacement is
executed with Gaussian noise of std SIGMA added (the gripper's effort is not perturbed), while each frame records the
expert's own clean action at the state the noisy execution reached. The data then shows how the expert corrects
a drift, which clean demonstrations never visit; only episodes that still succeed are kept.

`--post_success_steps K` keeps recording the expert for K steps after MetaWorld first reports success, where the
episode otherwise ends. Success is a threshold (reach-v3: the tool centre within 5 cm of the goal), so demonstrations
that stop at its first step never show the hand closer than the threshold nor coming to rest, and the chunks
predicted from their last frames are mostly padding; with K = the chunk size they are whole.

    python -m lerobot_discrete_policy.metaworld_demos --tasks reach-v3,button-press-topdown-v3 \
        --episodes 20 --root data/mw --image_size 64 [--layout cameras --cameras corner2,corner3]
"""

from __future__ import annotations

import argparse
import gc
import itertools
from pathlib import Path

import numpy as np

from .datasets import demos_cli, resize_frame, write_expert_demonstrations
from .metaworld_env import MetaworldCamerasEnv

LEROBOT_METAWORLD_FPS = 80  # lerobot.envs.configs.MetaworldEnv.fps
LEROBOT_RENDER_SIZE = 480  # lerobot's MetaworldEnv renders 480x480
MAX_STEPS = 500  # MetaWorld's max_path_length, as in lerobot's env
MT10 = (
    "reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3",
    "drawer-close-v3", "button-press-topdown-v3", "peg-insert-side-v3", "window-open-v3", "window-close-v3",
)  # fmt: skip


def resolve_groups(spec: str) -> dict[str, list[str]]:
    """`task` spec -> {group: tasks}: LeRobot's groups (easy, medium, hard, very_hard), `mt10`, or single tasks
    (each its own group), comma-separated — the grouping `lerobot-eval` reports per."""
    from lerobot.envs.metaworld import DIFFICULTY_TO_TASKS, TASK_DESCRIPTIONS

    groups: dict[str, list[str]] = {}
    for item in (s.strip() for s in spec.split(",") if s.strip()):
        if item in DIFFICULTY_TO_TASKS:
            groups[item] = list(DIFFICULTY_TO_TASKS[item])
        elif item == "mt10":
            groups[item] = list(MT10)
        elif item in TASK_DESCRIPTIONS:
            groups[item] = [item]
        else:
            raise ValueError(
                f"Unknown MetaWorld task or group {item!r}; groups: {sorted(DIFFICULTY_TO_TASKS)} and 'mt10'."
            )
    return groups


def resolve_tasks(spec: str) -> list[str]:
    return [t for tasks in resolve_groups(spec).values() for t in tasks]


LAYOUTS = ("lerobot", "cameras", "state")


def make_demo_env(
    task: str, layout: str, cameras: list[str], image_size: int, environment_state: bool, full_state: bool = False
) -> MetaworldCamerasEnv:
    if layout == "lerobot":
        cameras, image_size = ["corner2"], LEROBOT_RENDER_SIZE
    elif layout == "state":
        cameras = []
    return MetaworldCamerasEnv(
        task, tuple(cameras), image_size, environment_state, MAX_STEPS, full_state=full_state
    )


def _frame(obs: dict, layout: str, image_size: int) -> dict:
    if layout == "lerobot":
        frame = {"observation.image": resize_frame(obs["pixels"]["corner2"], (image_size, image_size))}
    else:
        frame = {f"observation.images.{cam}": img for cam, img in obs.get("pixels", {}).items()}
    frame["observation.state"] = obs["agent_pos"].astype(np.float32)
    if "environment_state" in obs:
        frame["observation.environment_state"] = obs["environment_state"].astype(np.float32)
    return frame


def expert_episode(
    env: MetaworldCamerasEnv,
    expert,
    seed: int,
    layout: str,
    image_size: int,
    expert_noise: float = 0.0,
    post_success_steps: int = 0,
):
    """Runs the scripted expert from a seeded initial state; returns its frames and whether it succeeded. With
    `expert_noise` > 0 the executed hand displacement is the expert's plus N(0, expert_noise^2) per axis (drawn from
    a generator seeded with `seed`), and the recorded action stays the expert's clean one (DART). The episode ends
    `post_success_steps` steps after the first success (the expert acting on), or at MetaWorld's step limit."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    frames = []
    succeeded_at = None
    for step in range(MAX_STEPS):
        if succeeded_at is not None and step - succeeded_at >= post_success_steps:
            break
        action = np.clip(expert.get_action(env.raw_observation), -1.0, 1.0).astype(np.float32)
        frames.append({**_frame(obs, layout, image_size), "action": action})
        executed = action.copy()
        if expert_noise > 0:
            executed[:3] = np.clip(executed[:3] + rng.normal(0.0, expert_noise, 3), -1.0, 1.0)
        obs, _, success, _, _ = env.step(executed)
        if success and succeeded_at is None:
            succeeded_at = step + 1
    return frames, succeeded_at is not None


def dataset_features(
    layout: str, cameras: list[str], image_size: int, environment_state: bool, full_state: bool = False
) -> dict:
    image = {"dtype": "image", "shape": (image_size, image_size, 3), "names": ["height", "width", "channel"]}
    keys = {
        "lerobot": ["observation.image"], "cameras": [f"observation.images.{c}" for c in cameras], "state": []
    }[layout]
    features = {key: image for key in keys}
    features["observation.state"] = {"dtype": "float32", "shape": (39 if full_state else 4,), "names": None}
    # MetaWorld's action: the hand's (scaled) xyz displacement and the gripper's effort
    features["action"] = {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]}
    if environment_state:
        features["observation.environment_state"] = {"dtype": "float32", "shape": (39,), "names": None}
    return features


def generate(
    tasks: list[str],
    episodes: int,
    root: Path,
    image_size: int = 64,
    layout: str = "lerobot",
    cameras: list[str] | None = None,
    environment_state: bool = True,
    seed: int = 0,
    repo_id: str = "local/metaworld",
    full_state: bool = False,
    expert_noise: float = 0.0,
    post_success_steps: int = 0,
) -> dict[str, float]:
    """Writes `episodes` successful expert episodes per task; returns the expert's success rate per task (with
    `expert_noise`, that of the noisy execution)."""
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS, TASK_POLICY_MAPPING

    if layout not in LAYOUTS:
        raise ValueError(f"layout={layout!r} must be one of {LAYOUTS}.")
    if not expert_noise >= 0:
        raise ValueError(f"expert_noise={expert_noise!r} must be a standard deviation >= 0.")
    if post_success_steps < 0:
        raise ValueError(f"post_success_steps={post_success_steps!r} must be a number of steps >= 0.")
    cameras = list(cameras or ["corner2", "corner3"])

    def attempts(task_idx: int, task: str):
        env = make_demo_env(task, layout, cameras, image_size, environment_state, full_state)
        expert = TASK_POLICY_MAPPING[task]()
        try:
            for tried in itertools.count():
                yield expert_episode(
                    env, expert, seed + 10_000 * task_idx + tried, layout, image_size, expert_noise, post_success_steps
                )
        finally:
            env.close()
            del env
            gc.collect()  # free the old GL context before the next env creates its own

    features = dataset_features(layout, cameras, image_size, environment_state, full_state)
    instructions = {task: TASK_DESCRIPTIONS[task] for task in tasks}
    return write_expert_demonstrations(
        root, repo_id, LEROBOT_METAWORLD_FPS, features, instructions, attempts, episodes, max_tries_per_episode=5
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", required=True, help="comma list of -v3 tasks, LeRobot groups or mt10")
    parser.add_argument("--episodes", type=int, default=20, help="successful demonstrations per task")
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--image_size", type=int, default=64)
    parser.add_argument("--layout", choices=LAYOUTS, default="lerobot")
    parser.add_argument("--cameras", default="corner2,corner3", help="cameras of the 'cameras' layout")
    parser.add_argument("--no_environment_state", action="store_true", help="omit observation.environment_state")
    parser.add_argument("--full_state", action="store_true", help="observation.state = the 39-D MetaWorld observation")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repo_id", default="local/metaworld")
    parser.add_argument("--expert_noise", type=float, default=0.0,
                        help="DART: std of the Gaussian noise added to the executed hand displacement (recorded "
                             "actions stay clean); 0 = plain demonstrations")
    parser.add_argument("--post_success_steps", type=int, default=0,
                        help="steps the expert goes on acting after MetaWorld first reports success; 0 = stop there")
    args = parser.parse_args()
    demos_cli(args.root, lambda: generate(
        resolve_tasks(args.tasks),
        args.episodes,
        args.root,
        args.image_size,
        args.layout,
        [c.strip() for c in args.cameras.split(",") if c.strip()],
        not args.no_environment_state,
        args.seed,
        args.repo_id,
        args.full_state,
        args.expert_noise,
        args.post_success_steps,
    ))


if __name__ == "__main__":
    main()
