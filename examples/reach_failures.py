"""How close does a trained policy get on MetaWorld's reach-v3, and how close do its demonstrations end? MetaWorld
counts reach-v3 solved when the tool centre (`tcp_center`) is within 5 cm of the goal. Each episode is run through
LeRobot's own eval rollout (`assembly_failures.traced_rollout`: the env seeds `lerobot-eval --seed=S` gives the
task's episodes) while a per-step callback reads the tool centre and the goal from the simulator. Per episode it
writes the distance at the start (`start_cm`), the closest reached (`closest_cm`) and at which step, the tool centre
minus the goal at that step (`offset_cm`, xyz: a bias the checkpoint's episodes share shows here) and the distance
at the end (`final_cm`).

`metaworld_demos` stops recording at an episode's first successful step (unless `--post_success_steps`), so every
recorded frame of a plain reach-v3 demonstration has the tool centre more than 5 cm from the goal. MetaWorld's
scripted reach expert moves the hand as the observation gives it (`observation.state` 0:3, the hand body) onto the
goal, not the tool centre; each row records how far the hand body sits above the tool centre (`hand_above_tcp_cm`,
at the first episode's reset).

    python examples/reach_failures.py --policy_path <run>/checkpoints/last/pretrained_model \\
        [--n_episodes 10 --seed 1000 --episode_length 200] [--policy_setting KEY=VALUE ...] \\
        [--out examples/results/reach_failures.jsonl]
"""

from __future__ import annotations

import argparse

import numpy as np

from assembly_failures import add_rollout_arguments, policy_settings, report_row, rollout_row, traced_rollout


def hand_above_tcp_cm(env) -> float:
    """How far (cm) the observed hand (MetaWorld's observation 0:3, the hand body the scripted expert steers onto
    the goal) sits above the tool centre that the success test measures, in one `MetaworldCamerasEnv`'s state."""
    return round(100 * float(env.unwrapped.raw_observation[2] - env.unwrapped._env.tcp_center[2]), 2)


def tcp_and_goal(env) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's (tool centre `tcp_center` xyz, goal xyz) of one `MetaworldCamerasEnv`, in metres."""
    sim = env.unwrapped._env
    return np.asarray(sim.tcp_center, dtype=float), np.asarray(sim._target_pos, dtype=float)


def episode_summary(tcp: np.ndarray, goal: np.ndarray, success: bool) -> dict:
    """One episode from its per-step tool-centre and goal positions, both (T, 3)."""
    distance = np.linalg.norm(tcp - goal, axis=1)
    closest = int(np.argmin(distance))
    return {
        "success": success,
        "start_cm": round(100 * float(distance[0]), 2),
        "closest_cm": round(100 * float(distance[closest]), 2),
        "closest_step": closest,
        "offset_cm": [round(100 * float(d), 2) for d in tcp[closest] - goal[closest]],
        "final_cm": round(100 * float(distance[-1]), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(parser)
    args = parser.parse_args()
    settings = policy_settings(args.policy_setting)

    trace, success, last_step = traced_rollout(args.policy_path, "reach-v3", args.n_episodes, args.seed,
                                               args.episode_length, False,
                                               lambda env: (*tcp_and_goal(env), hand_above_tcp_cm(env)), settings)
    episodes = []
    for i in range(args.n_episodes):
        tcp = np.stack([s[0] for s in trace[i]])
        goal = np.stack([s[1] for s in trace[i]])
        episodes.append({"seed": args.seed + i, "steps": last_step[i] + 1,
                         **episode_summary(tcp, goal, bool(success[i]))})
    row = rollout_row(args, "reach_failures.py", "reach-v3", settings, hand_above_tcp_cm=trace[0][0][2],
                      success_rate=100.0 * float(np.mean([e["success"] for e in episodes])), episodes=episodes)
    report_row(row, ("policy_path", "success_rate"), args.out)


if __name__ == "__main__":
    main()
