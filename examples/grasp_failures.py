"""Where does a trained policy lose the object on a MetaWorld pick task (pick-out-of-hole-v3, pick-place-v3)?
Each episode is run through LeRobot's own eval rollout (`assembly_failures.traced_rollout`: the env seeds
`lerobot-eval --seed=S` gives the task's episodes) while a per-step callback reads the tool centre (`tcp_center`),
the object (`_get_pos_objects()[:3]`) and the gripper's opening (MetaWorld's observation 3, the fingers' separation:
1 open; the scripted expert's fingers stop near 0.5 on the puck and close to about 0.3 on nothing).

Per episode: the closest the tool centre came to the object (`closest_cm`) and when, the smallest gripper opening
(`min_opening`), how far the tool centre was from the object when the fingers first closed past 0.6
(`closing_cm`, at `closing_step`; None if they never did), when the policy first gripped (`grip_step`: an action's
4th component above 0.05) and its median grip effort until the fingers closed (`grip_effort`), the first step
with the tool centre within 2 cm of the object (`reached_step`) and its median height above the object from then
until the fingers closed (`waiting_dz_cm`, negative below), how far the object rose above its
start (`lift_cm`), and the first stage it never reached (`stage`): `not_reached` (the tool centre never within
2 cm of the object, the expert's own grasp radius), `not_lifted` (reached, but the object never rose 2 cm: the
fingers closed beside it, too early or too late), `not_placed` (lifted, but not to the goal), or `success`.
Steps count the actions taken: step t is the state after t actions (0: the reset).

    python examples/grasp_failures.py --policy_path <run>/checkpoints/last/pretrained_model \\
        [--task pick-out-of-hole-v3 --n_episodes 10 --seed 1000 --episode_length 200] \\
        [--policy_setting KEY=VALUE ...] [--out examples/results/grasp_failures.jsonl]
"""

from __future__ import annotations

import argparse

import numpy as np

from assembly_failures import add_rollout_arguments, policy_settings, report_row, rollout_row, traced_rollout

REACHED_CM = 2.0  # the scripted pick experts start closing the fingers within 2 cm of the object in the table plane
LIFTED_CM = 2.0
# The fingers pass this opening on their way from open (1) to the scripted expert's grip on the object (about 0.48)
# or to shut on nothing (about 0.3); where the tool centre is then says whether the grasp was timed to the object
# (the experts: within about 1 cm) or closed before it got there.
CLOSING_OPENING = 0.6
GRIPPING_EFFORT = 0.05  # a commanded grip effort above this counts as gripping


def grasp_state(env) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Of one `MetaworldCamerasEnv`: the simulator's tool centre xyz and object xyz (metres), the gripper's opening
    (observation 3), and the grip effort the last action commanded (its 4th component as the simulator applied it,
    clipped to [-1, 1]: the finger actuators' control)."""
    sim = env.unwrapped._env
    return (np.asarray(sim.tcp_center, dtype=float).copy(), np.asarray(sim._get_pos_objects(), dtype=float)[:3].copy(),
            float(env.unwrapped.raw_observation[3]), float(sim.data.ctrl[0]))


def episode_summary(tcp: np.ndarray, obj: np.ndarray, opening: np.ndarray, effort: np.ndarray, success: bool) -> dict:
    """One episode from its per-step tool centre and object positions, both (T, 3) in metres, gripper opening (T,)
    and commanded grip effort (T,), entry t seen after t actions (entry 0: the reset). Steps are those indices."""
    distance = np.linalg.norm(tcp - obj, axis=1)
    closest = int(np.argmin(distance))
    closing = int(np.argmax(opening < CLOSING_OPENING)) if (opening < CLOSING_OPENING).any() else None
    until_closed = slice(None, None if closing is None else closing + 1)
    # The effort sets how fast the fingers close: the pick-out-of-hole expert grips at 0.1 all the way down, slow
    # enough to reach the puck before they shut.
    gripping = effort[until_closed]
    gripping = gripping[gripping > GRIPPING_EFFORT]
    grip = int(np.argmax(effort > GRIPPING_EFFORT)) if (effort > GRIPPING_EFFORT).any() else None
    # While the slow grip closes, the expert bobs the hand up and down over the puck (its target flips between the
    # puck and the goal as the puck rises); the checkpoints that held the hand lower closed their fingers later.
    near = 100 * distance < REACHED_CM
    reached = int(np.argmax(near)) if near.any() else None
    waiting = (tcp[:, 2] - obj[:, 2])[until_closed][reached:] if reached is not None else []
    lift_cm = 100 * float(obj[:, 2].max() - obj[0, 2])
    if success:
        stage = "success"
    elif 100 * distance[closest] > REACHED_CM:
        stage = "not_reached"
    elif lift_cm < LIFTED_CM:
        stage = "not_lifted"
    else:
        stage = "not_placed"
    return {
        "success": success, "stage": stage,
        "closest_cm": round(100 * float(distance[closest]), 2), "closest_step": closest,
        "min_opening": round(float(opening.min()), 3), "lift_cm": round(lift_cm, 2),
        "closing_step": closing, "closing_cm": None if closing is None else round(100 * float(distance[closing]), 2),
        "grip_step": grip, "grip_effort": round(float(np.median(gripping)), 3) if gripping.size else None,
        "reached_step": reached,
        "waiting_dz_cm": round(100 * float(np.median(waiting)), 2) if len(waiting) else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_arguments(parser)
    parser.add_argument("--task", default="pick-out-of-hole-v3")
    args = parser.parse_args()
    settings = policy_settings(args.policy_setting)

    trace, success, last_step = traced_rollout(args.policy_path, args.task, args.n_episodes, args.seed,
                                               args.episode_length, False, grasp_state, settings)
    episodes = []
    for i in range(args.n_episodes):
        tcp, obj, opening, effort = (np.stack([s[k] for s in trace[i]]) for k in range(4))
        episodes.append({"seed": args.seed + i, "steps": last_step[i] + 1,
                         **episode_summary(tcp, obj, opening, effort, bool(success[i]))})
    row = rollout_row(args, "grasp_failures.py", args.task, settings,
                      success_rate=100.0 * float(np.mean([e["success"] for e in episodes])), episodes=episodes)
    report_row(row, ("policy_path", "task", "success_rate"), args.out)


if __name__ == "__main__":
    main()
