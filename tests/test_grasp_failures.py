"""examples/grasp_failures.py: the per-episode stage, and the facts about MetaWorld's gripper that its BENCHMARKS.md
table reads the opening by (the expert's fingers close with the tool centre at the puck and stop near 0.5 on it;
closed on nothing they reach about 0.3)."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from grasp_failures import episode_summary, grasp_state  # noqa: E402


def _episode(tcp_x: list[float], obj_z: list[float], opening: list[float],
             effort: list[float] | None = None) -> tuple[np.ndarray, ...]:
    tcp = np.array([[x, 0.8, 0.05] for x in tcp_x])
    obj = np.array([[0.0, 0.8, z] for z in obj_z])
    return tcp, obj, np.array(opening), np.array(effort or [0.0] * len(tcp_x))


def test_episode_summary_names_the_first_stage_the_episode_never_reached():
    far = episode_summary(*_episode([0.2, 0.1, 0.05], [0.05, 0.05, 0.05], [1.0, 1.0, 1.0]), success=False)
    assert far["stage"] == "not_reached" and far["closest_cm"] == 5.0 and far["closest_step"] == 2

    empty_grasp = episode_summary(*_episode([0.1, 0.01, 0.0], [0.05, 0.05, 0.06], [1.0, 0.6, 0.3]), success=False)
    assert empty_grasp["stage"] == "not_lifted" and empty_grasp["min_opening"] == 0.3
    assert empty_grasp["lift_cm"] == 1.0 and empty_grasp["closest_step"] == 2
    assert empty_grasp["closing_step"] == 2 and empty_grasp["closing_cm"] == 1.0
    assert far["closing_step"] is None and far["closing_cm"] is None  # the fingers never closed
    assert far["grip_effort"] is None  # nor was any effort commanded
    early = episode_summary(*_episode([0.1, 0.05, 0.0], [0.05, 0.05, 0.05], [0.5, 0.3, 0.3], [0.8, 0.1, 0.1]),
                            success=False)
    assert early["closing_step"] == 0 and early["closing_cm"] == 10.0  # shut 10 cm before the object
    assert early["grip_effort"] == 0.8  # the effort up to the closing step only
    assert early["reached_step"] == 2 and early["waiting_dz_cm"] is None  # reached after the fingers had closed
    assert empty_grasp["reached_step"] == 1 and empty_grasp["waiting_dz_cm"] == -0.5  # level, then 1 cm below
    slow = episode_summary(*_episode([0.1, 0.05, 0.0], [0.05, 0.05, 0.05], [0.9, 0.8, 0.7], [0.0, 0.1, 0.3]),
                           success=False)
    assert slow["grip_effort"] == 0.2  # never closed: the median over the gripping steps of the episode
    assert slow["grip_step"] == 1 and early["grip_step"] == 0 and far["grip_step"] is None

    dropped = episode_summary(*_episode([0.1, 0.0, 0.0], [0.05, 0.05, 0.12], [1.0, 0.5, 0.48]), success=False)
    assert dropped["stage"] == "not_placed" and dropped["lift_cm"] == 7.0

    done = episode_summary(*_episode([0.2, 0.1, 0.05], [0.05, 0.05, 0.05], [1.0, 1.0, 1.0]), success=True)
    assert done["stage"] == "success" and done["success"] is True


def test_the_scripted_expert_grasps_the_puck_and_an_empty_grasp_closes_further():
    from lerobot.envs.metaworld import TASK_POLICY_MAPPING

    from lerobot_discrete_policy.metaworld_env import MetaworldCamerasEnv

    env = MetaworldCamerasEnv("pick-out-of-hole-v3", cameras=(), episode_length=200)
    env.reset(seed=1000)
    expert = TASK_POLICY_MAPPING["pick-out-of-hole-v3"]()  # the expert metaworld_demos records
    steps = [grasp_state(env)]  # as the rollout records: after the reset, then after each action
    for _ in range(200):
        _, _, success, _, _ = env.step(np.clip(expert.get_action(env.raw_observation), -1, 1))
        steps.append(grasp_state(env))
        if success:
            break
    tcp, obj, opening, effort = (np.stack([s[k] for s in steps]) for k in range(4))
    summary = episode_summary(tcp, obj, opening, effort, bool(success))
    assert success and summary["lift_cm"] > 2.0
    assert 0.4 < summary["min_opening"] < 0.6  # the fingers stop on the puck
    assert summary["closing_cm"] < 1.5  # and close with the tool centre at it
    assert summary["grip_effort"] == 0.1  # gripping gently all the way down (the grip the table compares with)
    assert summary["grip_step"] == 21 and 70 <= summary["closing_step"] <= 80  # from high above; shut 50 steps on
    assert summary["reached_step"] < summary["closing_step"]
    assert -1.8 < summary["waiting_dz_cm"] < -0.5  # bobbing over the puck while the fingers close, not held down

    empty = {}
    for grip in (0.1, 1.0):  # close where the hand starts, far from the puck
        env.reset(seed=1000)
        for _ in range(30):
            env.step(np.array([0.0, 0.0, 0.0, grip]))
        _, _, empty[grip], commanded = grasp_state(env)
        assert commanded == np.float32(grip)
    env.close()
    assert empty[1.0] < 0.35 < summary["min_opening"]  # shut on nothing
    assert empty[0.1] > 0.7  # the expert's grip closes slowly: open wide enough to take the puck 30 steps later
