"""MetaWorld scripted-expert demonstrations written as a LeRobotDataset in LeRobot's MetaWorld layout.

Frames match what `lerobot-eval --env.type=metaworld` gives a policy: `observation.image` from camera `corner2`
(flipped like LeRobot's env), `observation.state` (hand xyz + gripper), plus `observation.environment_state` (the
39-D MetaWorld state), the 4-D action and LeRobot's instruction string as `task`. Frames are rendered at LeRobot's
480x480 with fast software-rendering settings and downsampled to `--image_size` with the same antialiased bilinear
resize the policy applies to eval frames (`--policy.resize_images_to`).

    python -m lerobot_discrete_policy.metaworld_demos --tasks reach-v3,button-press-topdown-v3 \
        --episodes 20 --root data/mw --image_size 64
"""

from __future__ import annotations

import argparse
import gc
import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from .datasets import write_dataset

LEROBOT_METAWORLD_FPS = 80  # lerobot.envs.configs.MetaworldEnv.fps
RENDER_SIZE = 480  # lerobot's MetaworldEnv renders 480x480
MAX_STEPS = 500  # MetaWorld's max_path_length, as in lerobot's env


def resolve_tasks(spec: str) -> list[str]:
    """A comma list of `-v3` tasks, or one of LeRobot's groups (easy, medium, hard, very_hard)."""
    from lerobot.envs.metaworld import DIFFICULTY_TO_TASKS, TASK_DESCRIPTIONS

    tasks: list[str] = []
    for item in (s.strip() for s in spec.split(",") if s.strip()):
        if item in DIFFICULTY_TO_TASKS:
            tasks += list(DIFFICULTY_TO_TASKS[item])
        elif item in TASK_DESCRIPTIONS:
            tasks.append(item)
        else:
            raise ValueError(f"Unknown MetaWorld task or group {item!r}; groups: {sorted(DIFFICULTY_TO_TASKS)}.")
    return tasks


def make_fast_env(task: str):
    """The raw MetaWorld env as lerobot builds it (MT1, corner2 camera moved), with cheap rendering settings."""
    import metaworld
    import mujoco

    mt1 = metaworld.MT1(task, seed=42)
    env = mt1.train_classes[task](
        render_mode="rgb_array", camera_name="corner2", width=RENDER_SIZE, height=RENDER_SIZE
    )
    env.set_task(mt1.train_tasks[0])
    env.model.cam_pos[2] = [0.75, 0.075, 0.7]
    env.model.vis.quality.offsamples = 0  # no MSAA: ~5x faster software rendering
    env.reset()
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    viewer = env.mujoco_renderer._get_viewer("rgb_array")
    viewer.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    viewer.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return env


def render_corner2(env, image_size: int) -> np.ndarray:
    """(image_size, image_size, 3) uint8 frame, flipped like lerobot's env, resized like the policy resizes."""
    env.mujoco_renderer._get_viewer("rgb_array").make_context_current()
    image = np.flip(env.render(), (0, 1)).copy()
    if image_size == RENDER_SIZE:
        return image
    t = torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255.0
    t = F.interpolate(t, size=(image_size, image_size), mode="bilinear", antialias=True)
    return (t[0].permute(1, 2, 0).clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def expert_episode(
    env, policy, seed: int, image_size: int, environment_state: bool = True
) -> tuple[list[dict], bool]:
    """Runs the scripted expert from a seeded initial state; returns its frames and whether it succeeded."""
    env.seed(seed)
    raw_obs, _ = env.reset(seed=seed)
    frames = []
    for _ in range(MAX_STEPS):
        action = np.clip(policy.get_action(raw_obs), -1.0, 1.0).astype(np.float32)
        frame = {
            "observation.image": render_corner2(env, image_size),
            "observation.state": raw_obs[:4].astype(np.float32),
            "action": action,
        }
        if environment_state:
            frame["observation.environment_state"] = raw_obs.astype(np.float32)
        frames.append(frame)
        raw_obs, _, _, _, info = env.step(action)
        if info.get("success"):
            return frames, True
    return frames, False


def dataset_features(image_size: int, environment_state: bool = True) -> dict:
    features = {
        "observation.image": {
            "dtype": "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channel"],
        },
        "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
        "action": {"dtype": "float32", "shape": (4,), "names": None},
    }
    if environment_state:
        features["observation.environment_state"] = {"dtype": "float32", "shape": (39,), "names": None}
    return features


def generate(
    tasks: list[str],
    episodes: int,
    root: Path,
    image_size: int,
    seed: int = 0,
    repo_id: str = "local/metaworld",
    environment_state: bool = True,
) -> dict[str, float]:
    """Writes `episodes` successful expert episodes per task; returns the expert's success rate per task.

    `environment_state=False` gives exactly the stock `--env.type=metaworld` observations (it has no 39-D state).
    """
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS, TASK_POLICY_MAPPING
    from tqdm import tqdm

    success_rate: dict[str, float] = {}

    def all_episodes() -> Iterator[Iterator[dict]]:
        for task_idx, task in enumerate(tasks):
            env, policy = make_fast_env(task), TASK_POLICY_MAPPING[task]()
            kept = tried = 0
            with tqdm(total=episodes, desc=f"{task} demos") as bar:
                while kept < episodes:
                    if tried >= 5 * episodes:
                        raise RuntimeError(f"The {task} expert succeeded only {kept}/{tried} times; giving up.")
                    frames, ok = expert_episode(
                        env, policy, seed + 10_000 * task_idx + tried, image_size, environment_state
                    )
                    tried += 1
                    if ok:
                        kept += 1
                        bar.update(1)
                        yield ({**f, "task": TASK_DESCRIPTIONS[task]} for f in frames)
            success_rate[task] = kept / tried
            env.close()
            del env
            gc.collect()  # a stale GL context of the previous env makes the next one render black

    features = dataset_features(image_size, environment_state)
    write_dataset(root, repo_id, LEROBOT_METAWORLD_FPS, features, all_episodes())
    return success_rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", required=True, help="comma list of -v3 tasks or a LeRobot group")
    parser.add_argument("--episodes", type=int, default=20, help="successful demonstrations per task")
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--image_size", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repo_id", default="local/metaworld")
    parser.add_argument(
        "--no_environment_state",
        action="store_true",
        help="omit observation.environment_state (the stock --env.type=metaworld does not provide it)",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO)
    rates = generate(
        resolve_tasks(args.tasks),
        args.episodes,
        args.root,
        args.image_size,
        args.seed,
        args.repo_id,
        environment_state=not args.no_environment_state,
    )
    for task, rate in rates.items():
        print(f"expert success {task}: {rate:.0%}")
    print(f"dataset written to {args.root}")


if __name__ == "__main__":
    main()
