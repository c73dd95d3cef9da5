from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_discrete_policy.datasets import is_complete
from lerobot_discrete_policy.metaworld_demos import generate, resolve_groups, resolve_tasks

TASKS = ["reach-v3", "button-press-topdown-v3"]


def test_two_task_multi_camera_dataset_loads_with_the_right_features_and_instructions(tmp_path):
    root = tmp_path / "mw"
    rates = generate(TASKS, 2, root, image_size=32, layout="cameras", cameras=["corner2", "corner3"])
    assert set(rates) == set(TASKS) and all(0 < r <= 1 for r in rates.values())
    assert is_complete(root) and not (tmp_path / "mw.partial").exists()
    ds = LeRobotDataset("local/metaworld", root=root)
    assert ds.num_episodes == 4
    assert set(ds.meta.tasks.index) == {"Reach a goal position", "Press a button from the top"}
    assert ds.fps == 80
    item = ds[0]
    assert item["observation.images.corner2"].shape == (3, 32, 32)
    assert item["observation.images.corner3"].shape == (3, 32, 32)
    assert item["observation.state"].shape == (4,) and item["observation.environment_state"].shape == (39,)
    assert item["action"].shape == (4,) and item["task"] == "Reach a goal position"
    assert item["observation.images.corner2"].mean() > 0.08


def test_stock_layout_matches_lerobots_metaworld_env(tmp_path):
    generate(["reach-v3"], 1, tmp_path / "s", image_size=32, environment_state=False)
    ds = LeRobotDataset("local/metaworld", root=tmp_path / "s")
    assert set(ds.meta.camera_keys) == {"observation.image"}
    assert "observation.environment_state" not in ds.features


def test_state_layout_has_no_images_and_full_state_is_39_d(tmp_path):
    generate(["reach-v3"], 1, tmp_path / "s", layout="state")
    ds = LeRobotDataset("local/metaworld", root=tmp_path / "s")
    assert ds.meta.camera_keys == []
    item = ds[0]
    assert item["observation.state"].shape == (4,) and item["observation.environment_state"].shape == (39,)
    generate(["reach-v3"], 1, tmp_path / "f", layout="state", environment_state=False, full_state=True)
    full = LeRobotDataset("local/metaworld", root=tmp_path / "f")
    assert "observation.environment_state" not in full.features
    assert torch.equal(full[0]["observation.state"], item["observation.environment_state"])  # same seeded episode


def test_interrupted_generation_leaves_nothing_that_looks_complete(tmp_path, monkeypatch, caplog):
    import lerobot_discrete_policy.metaworld_demos as demos

    calls = {"n": 0}
    real = demos.expert_episode

    def dying(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(demos, "expert_episode", dying)
    with pytest.raises(KeyboardInterrupt):
        generate(["reach-v3"], 2, tmp_path / "mw", image_size=32)
    assert not (tmp_path / "mw").exists()
    assert not is_complete(tmp_path / "mw.partial")
    monkeypatch.setattr(demos, "expert_episode", real)
    with caplog.at_level("WARNING"):
        generate(["reach-v3"], 1, tmp_path / "mw", image_size=32)
    assert "starting clean" in caplog.text and is_complete(tmp_path / "mw")


def test_task_groups():
    assert resolve_groups("reach-v3,easy")["reach-v3"] == ["reach-v3"]
    assert len(resolve_tasks("mt10")) == 10 and len(resolve_tasks("medium")) == 11 and len(resolve_tasks("hard")) == 6
    with pytest.raises(ValueError, match="nope-v3"):
        resolve_tasks("nope-v3")


def _expert_episodes(task: str, *settings: dict) -> tuple[list[tuple[list[dict], bool]], object]:
    """The scripted expert's episode of `task` from env seed 3 (state layout), once per `expert_episode` keyword
    settings; and the expert."""
    from lerobot.envs.metaworld import TASK_POLICY_MAPPING

    from lerobot_discrete_policy.metaworld_demos import expert_episode, make_demo_env

    env = make_demo_env(task, "state", [], 64, environment_state=True)
    expert = TASK_POLICY_MAPPING[task]()
    try:
        return [expert_episode(env, expert, 3, "state", 64, **kw) for kw in settings], expert
    finally:
        env.close()


def test_expert_noise_perturbs_the_execution_and_records_the_experts_clean_action():
    episodes, expert = _expert_episodes("push-v3", {}, {"expert_noise": 0.3}, {"expert_noise": 0.3})
    (clean, _), (noisy, _), (again, _) = episodes
    # the noise is seeded by the episode: the same seed replays the same perturbed episode
    assert len(noisy) == len(again)
    assert all(np.array_equal(a["observation.state"], b["observation.state"]) for a, b in zip(noisy, again))
    # the execution left the clean expert's path...
    n = min(len(clean), len(noisy))
    drift = max(np.abs(c["observation.state"][:3] - d["observation.state"][:3]).max()
                for c, d in zip(clean[:n], noisy[:n]))
    assert drift > 0.01  # metres
    # ...and every recorded action is the expert's own at the state the noisy execution reached
    for frame in noisy:
        expected = np.clip(expert.get_action(frame["observation.environment_state"].astype(np.float64)), -1, 1)
        np.testing.assert_allclose(frame["action"], expected, atol=1e-5)
    with pytest.raises(ValueError, match="expert_noise"):
        generate(["reach-v3"], 1, Path("unused"), layout="state", expert_noise=-0.1)


def test_post_success_steps_extend_the_episode_past_its_first_success_and_keep_what_came_before():
    ((plain, plain_ok), (longer, longer_ok)), _ = _expert_episodes("reach-v3", {}, {"post_success_steps": 16})
    assert plain_ok and longer_ok
    assert len(longer) == len(plain) + 16
    for a, b in zip(plain, longer):
        np.testing.assert_array_equal(a["observation.environment_state"], b["observation.environment_state"])
        np.testing.assert_array_equal(a["action"], b["action"])
    # the extra frames are the expert acting on at the goal: the hand keeps to within the success threshold's reach
    goal = longer[0]["observation.environment_state"][-3:]
    last_hand = longer[-1]["observation.environment_state"][:3]
    assert np.linalg.norm(last_hand - goal) < np.linalg.norm(plain[-1]["observation.environment_state"][:3] - goal)
    with pytest.raises(ValueError, match="post_success_steps"):
        generate(["reach-v3"], 1, Path("unused"), layout="state", post_success_steps=-1)
