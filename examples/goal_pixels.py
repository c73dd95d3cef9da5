"""How many pixels the task's goal marker covers in Tier V's cameras, at a given image size: each reset is drawn
twice, with MetaWorld's `goal` site shown and hidden (alpha 0), and the pixels that differ are counted. A task
whose goal is only a marker (reach) cannot be solved from the images unless the marker is seen; tasks whose goal
site is already hidden (alpha 0) or lies behind other geometry give 0, and tasks with no `goal` site (e.g.
button-press-topdown) `null`: their goal is implied by the objects.

    python examples/goal_pixels.py --tasks mt10 --image_sizes 48,96 [--seeds 10] \
        [--out examples/results/goal_pixels.jsonl]

One line per (task, image size): per camera, the mean, min and max over `--seeds` resets (env seeds 1000, 1001,
...: the evaluation's seeds).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from provenance import machine, repo_commit, utc_stamp

# Channel sum of |shown - hidden| above which a pixel counts as the marker's (JPEG-free renders: 0 elsewhere).
DIFFERENCE_THRESHOLD = 30


def goal_pixels(task: str, image_size: int, cameras: tuple[str, ...], seeds: list[int]) -> dict[str, list[int]] | None:
    """{camera: [marker pixels at each seed]}; None where the task's model has no `goal` site."""
    import mujoco

    from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnv

    env = MetaworldCamerasEnv(task, cameras=cameras, image_size=image_size, environment_state=False)
    counts: dict[str, list[int]] = {cam: [] for cam in cameras}
    try:
        for seed in seeds:
            env.reset(seed=seed)
            model = env._env.model
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "goal")
            if site < 0:
                return None
            rgba = model.site_rgba[site].copy()
            shown = env.render_cameras()
            model.site_rgba[site, 3] = 0.0
            hidden = env.render_cameras()
            model.site_rgba[site] = rgba
            for cam in cameras:
                diff = np.abs(shown[cam].astype(np.int32) - hidden[cam].astype(np.int32)).sum(-1)
                counts[cam].append(int((diff > DIFFERENCE_THRESHOLD).sum()))
    finally:
        env.close()
    return counts


def main() -> None:
    from lerobot_discrete_policy.metaworld_demos import resolve_tasks

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default="mt10", help="a group (mt10, medium, ...) or comma-separated tasks")
    parser.add_argument("--image_sizes", default="48,96", help="comma-separated square render sizes")
    parser.add_argument("--cameras", default="corner2,corner3", help="Tier V's cameras")
    parser.add_argument("--seeds", type=int, default=10, help="resets per task, env seeds 1000, 1001, ...")
    parser.add_argument("--out", type=Path, default=Path("examples/results/goal_pixels.jsonl"))
    args = parser.parse_args()
    cameras = tuple(c for c in args.cameras.split(",") if c)
    seeds = list(range(1000, 1000 + args.seeds))
    command = shlex.join(["python", "examples/goal_pixels.py", *sys.argv[1:]])
    provenance = {"date": utc_stamp(), "machine": machine(), "commit": repo_commit(), "cmd": command}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("a") as f:
        for task in resolve_tasks(args.tasks):
            for size in (int(s) for s in args.image_sizes.split(",")):
                counts = goal_pixels(task, size, cameras, seeds)
                pixels = None if counts is None else {
                    cam: {"mean": float(np.mean(v)), "min": min(v), "max": max(v)} for cam, v in counts.items()}
                row = {"task": task, "image_size": size, "seeds": len(seeds), "pixels": pixels, **provenance}
                f.write(json.dumps(row) + "\n")
                print(task, size, pixels and {cam: p["mean"] for cam, p in pixels.items()}, flush=True)


if __name__ == "__main__":
    main()
