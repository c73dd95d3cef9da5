"""examples/reach_failures.py: the per-episode summary, and the fact about MetaWorld's reach-v3 expert that its
BENCHMARKS.md table states (it steers the observed hand body, above the tool centre, onto the goal)."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from reach_failures import episode_summary, hand_above_tcp_cm, tcp_and_goal  # noqa: E402


def test_episode_summary_finds_the_closest_step_and_the_offset_there():
    goal = np.tile([0.0, 0.8, 0.2], (4, 1))
    tcp = np.array([[0.0, 0.6, 0.2], [0.03, 0.79, 0.15], [0.06, 0.8, 0.15], [0.1, 0.8, 0.2]])
    summary = episode_summary(tcp, goal, success=False)
    assert summary["start_cm"] == 20.0 and summary["closest_step"] == 1 and summary["final_cm"] == 10.0
    assert summary["closest_cm"] == round(100 * float(np.linalg.norm([0.03, -0.01, -0.05])), 2)
    assert summary["offset_cm"] == [3.0, -1.0, -5.0] and summary["success"] is False


def test_the_scripted_reach_expert_ends_with_the_tool_centre_below_the_goal():
    from lerobot.envs.metaworld import TASK_POLICY_MAPPING

    from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnv

    env = MetaworldCamerasEnv("reach-v3", cameras=(), episode_length=200)
    env.reset(seed=1000)
    assert 3.0 < hand_above_tcp_cm(env) < 6.0  # the observed hand is the body above the fingers
    expert = TASK_POLICY_MAPPING["reach-v3"]()  # the expert metaworld_demos records
    for _ in range(200):
        _, _, success, _, _ = env.step(np.clip(expert.get_action(env.raw_observation), -1, 1))
        if success:
            break
    tcp, goal = tcp_and_goal(env)
    env.close()
    assert success and np.linalg.norm(tcp - goal) <= 0.05
    assert tcp[2] - goal[2] < -0.02  # success is reached with the tool centre well below the goal
