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
`final_height_above_peg_cm`). The offset splits into two parts, because MetaWorld's scripted expert
(`SawyerAssemblyV3Policy`) carries the *hand* to a point 12 cm beside the peg and lowers it once within 2 cm of it,
whatever the grasp: where the hand held the nut
(`grasp_offset_cm`: hand minus the nut's handle, MetaWorld's observed object position, in the table plane, when the
handle first rose 2 cm) and where it carried the hand (`hand_offset_xy_cm`: hand minus peg at the closest step).
A grasp a centimetre off the demonstrations' moves the nut by as much, and the expert's behaviour it imitates does
not correct for it.

    python examples/assembly_failures.py --policy_path <run>/checkpoints/last/pretrained_model \
        [--n_episodes 10 --seed 1000 --episode_length 200] [--full_state] [--dataset_root <its dataset>] \
        [--policy_setting n_action_steps=1 --policy_setting temporal_ensemble_coeff=0.01] \
        [--out examples/results/assembly_failures.jsonl]

`--full_state` for checkpoints trained on the 39-D state as `observation.state` (`multi_task_dit` here).
`--policy_setting KEY=VALUE` (repeatable) runs the checkpoint under an inference setting, as
`lerobot-eval --policy.KEY=VALUE` would (the rows of examples/benchmark_inference.py).
`--dataset_root` (the checkpoint's training dataset) adds, per episode, how far its peg is from the nearest peg of
the demonstrations (`demo_peg_distance_cm`): episodes far from every demonstration test interpolation over goals; and
the demonstrations' own grasp and hand offsets (`demo_grasp_offset_cm`, `demo_hand_offset_xy_cm`: the grasp as
above, the hand minus the peg at their last, successful frame; means over the demos), the references the
episodes' offsets are read against.
`--seed 0 --n_episodes 20` on a `hard` dataset replays the demonstrations' own initial states (`metaworld_demos`
seeds task i's attempts from `10000 * i`, assembly-v3 is the first task of `hard`, and its expert never failed there).
"""

from __future__ import annotations

import argparse
import dataclasses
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
HAND, NUT_HANDLE, GOAL = slice(0, 3), slice(4, 7), slice(36, 39)  # in MetaWorld's 39-D observation


def nut_and_peg(env) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's (nut centre xyz, peg top xyz) of one `MetaworldCamerasEnv`, in metres."""
    sim = env.unwrapped._env
    return np.asarray(sim._get_site_pos("RoundNut"), dtype=float), np.asarray(sim._target_pos, dtype=float)


def assembly_state(env) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`nut_and_peg` and the env's 39-D MetaWorld observation (what the demonstrations record), all float."""
    return (*nut_and_peg(env), np.asarray(env.unwrapped.raw_observation, dtype=float))


def grasp_offset(hand: np.ndarray, handle: np.ndarray) -> list[float] | None:
    """Where the hand holds the nut: hand minus nut handle in the table plane, in cm, at the first step the handle
    is `LIFT_HEIGHT` above its starting height; None if it never is. hand, handle: (T, 3) in metres."""
    lifted = handle[:, 2] > handle[0, 2] + LIFT_HEIGHT
    if not lifted.any():
        return None
    t = int(np.argmax(lifted))
    return [round(100 * float(d), 2) for d in hand[t, :2] - handle[t, :2]]


def episode_stage(nut: np.ndarray, peg: np.ndarray, success: bool, hand: np.ndarray | None = None) -> dict:
    """Classify one episode from its per-step nut and peg positions, both (T, 3); with the hand's (T, 3), also
    where the hand was (minus the peg, xy) at the closest step."""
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
        **({"hand_offset_xy_cm": [round(100 * float(d), 2) for d in hand[closest, :2] - peg[closest, :2]]
            if closest is not None else None} if hand is not None else {}),
        "final_radius_cm": round(100 * float(radius[-1]), 2),
        "final_height_above_peg_cm": round(100 * float(nut[-1, 2] - peg[-1, 2]), 2),
        "max_nut_height_cm": round(100 * float(nut[:, 2].max()), 2),
    }


def demo_assembly_states(dataset_root: str, repo_id: str = "local/metaworld") -> list[np.ndarray]:
    """The 39-D MetaWorld observation (`observation.environment_state`) of every frame of the dataset's
    assembly-v3 episodes, one (T, 39) array per episode."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS

    ds = LeRobotDataset(repo_id, root=dataset_root)
    if "observation.environment_state" not in ds.meta.features:
        raise ValueError(f"{dataset_root} has no observation.environment_state: the peg position is not recorded.")
    bounds = zip(ds.meta.episodes["dataset_from_index"], ds.meta.episodes["dataset_to_index"])
    frames = ds.hf_dataset.with_format("numpy")
    episodes = [np.asarray(frames[int(a) : int(b)]["observation.environment_state"], dtype=float)
                for a, b in bounds if ds[int(a)]["task"] == TASK_DESCRIPTIONS["assembly-v3"]]
    if not episodes:
        raise ValueError(f"{dataset_root} has no assembly-v3 episode "
                         f"(instruction {TASK_DESCRIPTIONS['assembly-v3']!r}).")
    return episodes


def demo_reference(episodes: list[np.ndarray]) -> dict:
    """From the demonstrations' (T, 39) observations: their pegs (n_demos, 3) and their mean grasp offset and
    hand offset from the peg at the last (successful) frame, both xy in cm (`grasp_offset`)."""
    grasps = [g for g in (grasp_offset(e[:, HAND], e[:, NUT_HANDLE]) for e in episodes) if g is not None]
    hands = [100 * (e[-1, HAND][:2] - e[-1, GOAL][:2]) for e in episodes]
    return {"pegs": np.stack([e[0, GOAL] for e in episodes]),
            "demo_grasp_offset_cm": [round(float(v), 2) for v in np.mean(grasps, 0)] if grasps else None,
            "demo_hand_offset_xy_cm": [round(float(v), 2) for v in np.mean(hands, 0)]}


def policy_settings(pairs: list[str] | None) -> dict[str, Any]:
    """`KEY=VALUE` strings as policy config fields; a value is read as JSON where it parses (`1`, `0.01`, `true`),
    else kept as a string."""
    settings = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--policy_setting {pair!r}: expected KEY=VALUE, e.g. n_action_steps=1.")
        try:
            settings[key] = json.loads(value)
        except json.JSONDecodeError:
            settings[key] = value
    return settings


def traced_rollout(
    policy_path: str, task: str, n_episodes: int, seed: int, episode_length: int, full_state: bool,
    observe: Callable[[Any], Any], settings: dict[str, Any] | None = None,
) -> tuple[list[list[Any]], np.ndarray, list[int]]:
    """Runs `n_episodes` state-only episodes of `task` as one batch through LeRobot's eval rollout (env seeds
    seed, seed + 1, ..., the policy's sampling noise seeded as lerobot-eval does) and calls `observe(sub_env)` on
    each episode's env after the reset and after every step; `settings` replaces fields of the checkpoint's config
    (its own validation runs: e.g. temporal ensembling needs n_action_steps=1). Returns per episode the
    observations up to its last step (`trace[i][t + 1]` is what `observe` saw after action t), whether it
    succeeded (n_episodes,) bool, and the index of its last step."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout
    from lerobot.utils.random_utils import set_seed

    from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnvConfig

    env_cfg = MetaworldCamerasEnvConfig(task=task, cameras=[], episode_length=episode_length,
                                        environment_state=not full_state, full_state=full_state)
    policy_cfg = PreTrainedConfig.from_pretrained(policy_path)
    unknown = sorted(set(settings or {}) - {f.name for f in dataclasses.fields(policy_cfg)})
    if unknown:
        raise ValueError(f"--policy_setting {unknown}: not fields of {type(policy_cfg).__name__} ({policy_path}).")
    policy_cfg = dataclasses.replace(policy_cfg, **(settings or {}))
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
    parser.add_argument("--policy_setting", action="append", metavar="KEY=VALUE",
                        help="an inference setting, as lerobot-eval --policy.KEY=VALUE (repeatable)")
    parser.add_argument("--out", type=Path, help="append one JSON line here")


def rollout_row(args: argparse.Namespace, script: str, task: str, settings: dict[str, Any], **fields: Any) -> dict:
    """One diagnostic's JSON line: the checkpoint and episodes `add_rollout_arguments` read, the inference setting
    (if any), the diagnostic's own `fields`, and the command, date, machine and commit that produced it."""
    return {
        "policy_path": args.policy_path, "checkpoint_written": checkpoint_written(args.policy_path),
        "task": task, "n_episodes": args.n_episodes, "seed": args.seed, "episode_length": args.episode_length,
        **({"policy_settings": settings} if settings else {}), **fields,
        "command": f"python examples/{script} " + " ".join(sys.argv[1:]),
        "date": utc_stamp(), "machine": machine(), "commit": repo_commit(),
    }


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
    settings = policy_settings(args.policy_setting)
    # a bad dataset fails before any rollout
    demos = demo_reference(demo_assembly_states(args.dataset_root)) if args.dataset_root else None

    trace, success, last_step = traced_rollout(args.policy_path, "assembly-v3", args.n_episodes, args.seed,
                                               args.episode_length, args.full_state, assembly_state, settings)
    episodes = []
    for i in range(args.n_episodes):
        nut, peg, obs = (np.stack([s[k] for s in trace[i]]) for k in range(3))
        episode = {"seed": args.seed + i, "steps": last_step[i] + 1,
                   **episode_stage(nut, peg, bool(success[i]), hand=obs[:, HAND]),
                   "grasp_offset_cm": grasp_offset(obs[:, HAND], obs[:, NUT_HANDLE])}
        if demos is not None:
            nearest = np.linalg.norm(demos["pegs"][:, :2] - peg[0, :2], axis=1).min()
            episode["demo_peg_distance_cm"] = round(100 * float(nearest), 2)
        episodes.append(episode)
    row = rollout_row(
        args, "assembly_failures.py", "assembly-v3", settings, dataset_root=args.dataset_root,
        **({k: demos[k] for k in ("demo_grasp_offset_cm", "demo_hand_offset_xy_cm")} if demos else {}),
        stages=dict(Counter(e["stage"] for e in episodes)),
        success_rate=100.0 * float(np.mean([e["stage"] == "success" for e in episodes])), episodes=episodes,
    )
    report_row(row, ("policy_path", "stages", "success_rate"), args.out)


if __name__ == "__main__":
    main()
