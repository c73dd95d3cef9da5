import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline

from lerobot_discrete_policy import make_discrete_pre_post_processors

from conftest import make_tiny_config

STATS = {
    "observation.state": {"mean": torch.ones(4), "std": 2 * torch.ones(4)},
    "action": {"mean": torch.zeros(4), "std": 4 * torch.ones(4)},
}


def _sample():
    return {
        "observation.image": torch.rand(3, 32, 32),
        "observation.state": torch.full((4,), 3.0),
        "action": torch.full((4, 4), 8.0),
        "task": "Push the puck to a goal",
    }


def test_preprocessor_tokenizes_normalizes_and_round_trips(text_encoder_path, tmp_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    pre, post = make_discrete_pre_post_processors(cfg, STATS)
    out = pre(_sample())
    assert out["observation.language.tokens"].shape == (1, cfg.tokenizer_max_length)
    assert torch.allclose(out["observation.state"], torch.ones(1, 4))  # (3 - 1) / 2
    assert torch.allclose(post(torch.ones(1, 4)), torch.full((1, 4), 4.0))
    pre.save_pretrained(tmp_path)
    reloaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    again = reloaded(_sample())
    assert torch.equal(again["observation.language.tokens"], out["observation.language.tokens"])
    assert torch.equal(again["observation.state"], out["observation.state"])


def test_missing_task_is_a_clear_error(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    pre, _ = make_discrete_pre_post_processors(cfg, STATS)
    sample = _sample()
    del sample["task"]
    with pytest.raises(ValueError, match="no 'task' instruction"):
        pre(sample)


def test_no_tokenizer_without_language(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], use_language=False)
    pre, _ = make_discrete_pre_post_processors(cfg, STATS)
    sample = _sample()
    del sample["task"]
    assert "observation.language.tokens" not in pre(sample)


@pytest.mark.parametrize("task", ["", "   "])
def test_empty_instruction_is_refused_naming_the_episode(text_encoder_path, task):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    pre, _ = make_discrete_pre_post_processors(cfg, STATS)
    sample = {**_sample(), "task": task, "episode_index": torch.tensor(5)}
    with pytest.raises(ValueError, match=r"Empty instruction \('task'\) at episodes \[5\]"):
        pre(sample)
