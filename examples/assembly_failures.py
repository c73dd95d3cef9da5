"""How does a trained policy fail MetaWorld's assembly-v3? Each episode is run through LeRobot's own eval rollout
(`lerobot.scripts.lerobot_eval.rollout`, the env seeds `lerobot-eval --seed=S` gives the task's episodes) while a
per-step callback reads the simulator: the round nut's centre (MetaWorld's `RoundNut` site, the point its success
test uses) against the peg (`_target_pos`). MetaWorld counts success when the nut is within 2 cm of the peg's axis
(`aligned`) and below the peg's top (`hooked`); each episode is put in the first stage it never reached:

- `not_lifted`: the nut never rose 2 cm off the table (no grasp, or it slipped before lifting);
- `not_aligned`: lifted, but never within 2 cm of the peg's axis (the placement is off by more than the tolerance);
- `not_lowered`: within 2 cm of the axis at some step but never lowered onto the peg while there;
- `success`.

Per episode it writes the closest xy distance to the peg's axis reached while lifted (`min_radius_cm`), the nut's
xy offset from the axis at that step (`offset_xy_cm`) and where the nut ended (`final_radius_cm`,
`final_height_above_peg_cm`).

    python examples/assembly_failures.py --policy_path <run>/checkpoints/last/pretrained_model \
        [--n_episodes 10 --seed 1000 --episode_length 200] [--full_state] [--dataset_root <its dataset>] \
        [--out examples/results/assembly_failures.jsonl]

`--full_state` for checkpoints trained on the 39-D state as `observation.state` (`multi_task_dit` here).
`--dataset_root` (the checkpoint's training dataset) adds, per episode, how far its peg is from the nearest peg of
the demonstrations (`demo_peg_distance_cm`): episodes far from every demonstration test interpolation over goals.
`--seed 0 --n_episodes 20` on a `hard` dataset replays the demonstrations' own initial states (`metaworld_demos`
seeds task i's attempts from `10000 * i`, assembly-v3 is the first task of `hard`, and its expert never failed there).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from provenance import checkpoint_written, machine, repo_commit, utc_stamp

ALIGN_RADIUS = 0.02  # MetaWorld's `_reward_pos`: aligned = radius < 0.02
LIFT_HEIGHT = 0.02  # its `lifted`: nut centre above 2 cm


def nut_and_peg(env) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's (nut centre xyz, peg top xyz) of one `MetaworldCamerasEnv`, in metres."""
    sim = env.unwrapped._env
    return np.asarray(sim._get_site_pos("RoundNut"), dtype=float), np.asarray(sim._target_pos, dtype=float)


def episode_stage(nut: np.ndarray, peg: np.ndarray, success: bool) -> dict:
    """Classify one episode from its per-step nut and peg positions, both (T, 3)."""
    radius = np.linalg.norm(peg[:, :2] - nut[:, :2], axis=1)
    lifted = nut[:, 2] > LIFT_HEIGHT
    aligned = lifted & (radius < ALIGN_RADIUS)
    if success:
        stage = "success"
    elif not lifted.any():
        stage = "not_lifted"
    elif not aligned.any():
        stage = "not_aligned"
    else:
        stage = "not_lowered"
    closest = int(np.flatnonzero(lifted)[np.argmin(radius[lifted])]) if lifted.any() else None
    return {
        "stage": stage,
        "min_radius_cm": round(100 * float(radius[closest]), 2) if closest is not None else None,
        # Nut minus peg in the table plane at that step: a bias shared by a checkpoint's episodes shows here.
        "offset_xy_cm": [round(100 * float(d), 2) for d in nut[closest, :2] - peg[closest, :2]]
        if closest is not None else None,
        "final_radius_cm": round(100 * float(radius[-1]), 2),
        "final_height_above_peg_cm": round(100 * float(nut[-1, 2] - peg[-1, 2]), 2),
        "max_nut_height_cm": round(100 * float(nut[:, 2].max()), 2),
    }


def demo_pegs(dataset_root: str, repo_id: str = "local/metaworld") -> np.ndarray:
    """Peg positions (n_demos, 3) of the dataset's assembly-v3 episodes: MetaWorld's goal, entries 36:39 of
    `observation.environment_state`, at each episode's first frame."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS

    ds = LeRobotDataset(repo_id, root=dataset_root)
    if "observation.environment_state" not in ds.meta.features:
        raise ValueError(f"{dataset_root} has no observation.environment_state: the peg position is not recorded.")
    first = [ds[int(i)] for i in ds.meta.episodes["dataset_from_index"]]
    pegs = [f["observation.environment_state"][36:39].numpy() for f in first
            if f["task"] == TASK_DESCRIPTIONS["assembly-v3"]]
    if not pegs:
        raise ValueError(f"{dataset_root} has no assembly-v3 episode "
                         f"(instruction {TASK_DESCRIPTIONS['assembly-v3']!r}).")
    return np.stack(pegs).astype(float)


def traced_rollout(
    policy_path: str, task: str, n_episodes: int, seed: int, episode_length: int, full_state: bool,
    observe: Callable[[Any], Any],
) -> tuple[list[list[Any]], np.ndarray, list[int]]:
    """Runs `n_episodes` state-only episodes of `task` as one batch through LeRobot's eval rollout (env seeds
    seed, seed + 1, ..., the policy's sampling noise seeded as lerobot-eval does) and calls `observe(sub_env)` on
    each episode's env after the reset and after every step. Returns per episode the observations up to its last
    step (`trace[i][t + 1]` is what `observe` saw after action t), whether it succeeded (n_episodes,) bool, and
    the index of its last step."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout
    from lerobot.utils.random_utils import set_seed

    from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnvConfig

    env_cfg = MetaworldCamerasEnvConfig(task=task, cameras=[], episode_length=episode_length,
                                        environment_state=not full_state, full_state=full_state)
    policy_cfg = PreTrainedConfig.from_pretrained(policy_path)
    policy_cfg.pretrained_path = policy_path
    policy_cfg.device = "cpu"
    set_seed(seed)  # as lerobot-eval: the policy's sampling noise starts from this seed
    envs = env_cfg.create_envs(n_envs=n_episodes)
    ((_, by_task_id),) = envs.items()
    vec_env = by_task_id[0]
    policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg).eval()
    pre, post = make_pre_post_processors(policy_cfg=policy_cfg, pretrained_path=policy_path,
                                         preprocessor_overrides={"device_processor": {"device": "cpu"}})
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)

    trace: list[list[Any]] = [[] for _ in range(n_episodes)]

    def record(env) -> None:
        for i, sub in enumerate(env.envs):
            trace[i].append(observe(sub))

    with torch.no_grad():
        out = rollout(vec_env, policy, env_pre, env_post, pre, post,
                      seeds=list(range(seed, seed + n_episodes)), render_callback=record)
    vec_env.close()
    done, success_per_step = out["done"].numpy(), out["success"].numpy()
    last = [int(np.argmax(d)) if d.any() else done.shape[1] - 1 for d in done]
    success = np.array([bool(success_per_step[i, t]) for i, t in enumerate(last)])
    return [trace[i][: t + 2] for i, t in enumerate(last)], success, last


def add_rollout_arguments(parser: argparse.ArgumentParser) -> None:
    """The checkpoint and episode flags every closed-loop diagnostic here takes (as `traced_rollout`'s)."""
    parser.add_argument("--policy_path", required=True)
    parser.add_argument("--n_episodes", type=int, default=10, help="run as one batch of envs, as lerobot-eval does")
    parser.add_argument("--seed", type=int, default=1000, help="as lerobot-eval --seed: episode i gets seed + i")
    parser.add_argument("--episode_length", type=int, default=200)
    parser.add_argument("--out", type=Path, help="append one JSON line here")


def report_row(row: dict, summary_keys: tuple[str, ...], out: Path | None) -> None:
    """Prints the row's `summary_keys` and then each of its episodes; appends the whole row to `out` if given."""
    print(json.dumps({k: row[k] for k in summary_keys}))
    for e in row["episodes"]:
        print(json.dumps(e))
    if out:
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(parser)
    parser.add_argument("--full_state", action="store_true", help="39-D observation.state, no environment_state")
    parser.add_argument("--dataset_root", help="the training dataset: adds each peg's distance to the demos' pegs")
    args = parser.parse_args()
    pegs = demo_pegs(args.dataset_root) if args.dataset_root else None  # a bad dataset fails before any rollout

    trace, success, last_step = traced_rollout(args.policy_path, "assembly-v3", args.n_episodes, args.seed,
                                               args.episode_length, args.full_state, nut_and_peg)
    episodes = []
    for i in range(args.n_episodes):
        nut = np.stack([s[0] for s in trace[i]])
        peg = np.stack([s[1] for s in trace[i]])
        episode = {"seed": args.seed + i, "steps": last_step[i] + 1, **episode_stage(nut, peg, bool(success[i]))}
        if pegs is not None:
            nearest = np.linalg.norm(pegs[:, :2] - peg[0, :2], axis=1).min()
            episode["demo_peg_distance_cm"] = round(100 * float(nearest), 2)
        episodes.append(episode)
    row = {
        "policy_path": args.policy_path, "checkpoint_written": checkpoint_written(args.policy_path),
        "task": "assembly-v3", "n_episodes": args.n_episodes, "seed": args.seed,
        "episode_length": args.episode_length, "dataset_root": args.dataset_root,
        "stages": dict(Counter(e["stage"] for e in episodes)),
        "success_rate": 100.0 * float(np.mean([e["stage"] == "success" for e in episodes])),
        "episodes": episodes, "command": "python examples/assembly_failures.py " + " ".join(sys.argv[1:]),
        "date": utc_stamp(), "machine": machine(), "commit": repo_commit(),
    }
    report_row(row, ("policy_path", "stages", "success_rate"), args.out)


if __name__ == "__main__":
    main()
