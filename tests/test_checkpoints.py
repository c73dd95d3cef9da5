import json
import os

import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from safetensors.torch import load_file, save_file

from lerobot_discrete_policy import DiscretePolicy
from lerobot_discrete_policy.checkpoints import (
    CHECKPOINT_FILES,
    CheckpointError,
    is_complete_checkpoint,
    load_weights,
    repair_last_checkpoint,
    save_weights,
)

from conftest import TASKS, make_tiny_config


@pytest.fixture
def saved(text_encoder_path, tmp_path):
    policy = DiscretePolicy(make_tiny_config(text_encoder_path, ["observation.image"]))
    policy.training_instructions = set(TASKS)
    policy.save_pretrained(tmp_path / "policy")
    return policy, tmp_path / "policy"


def test_round_trip_keeps_weights_and_training_instructions(saved):
    policy, path = saved
    loaded = DiscretePolicy.from_pretrained(path)
    assert loaded.training_instructions == set(TASKS)
    for (k, a), (_, b) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


def test_only_json_and_safetensors_are_written(saved):
    # nothing that needs pickle (torch.load) to read: loading cannot execute code
    _, path = saved
    assert {p.suffix for p in path.iterdir()} <= {".json", ".safetensors"}


def test_truncated_weights_are_refused(saved):
    _, path = saved
    data = (path / "model.safetensors").read_bytes()
    (path / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="model.safetensors is not a readable safetensors file"):
        DiscretePolicy.from_pretrained(path)


def test_tampered_weights_are_refused(saved):
    _, path = saved
    data = bytearray((path / "model.safetensors").read_bytes())
    data[-5] ^= 0xFF  # one byte of the last tensor
    (path / "model.safetensors").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="do not match the digest"):
        DiscretePolicy.from_pretrained(path)


def test_weights_without_our_header_or_with_nan_are_refused(saved, tmp_path):
    _, path = saved
    weights = load_file(path / "model.safetensors")
    save_file(weights, tmp_path / "plain.safetensors")
    with pytest.raises(CheckpointError, match="checkpoint format unknown"):
        load_weights(tmp_path / "plain.safetensors")
    weights["vqvae.quantizer.codebook.weight"][0, 0] = float("nan")
    save_weights(weights, tmp_path / "nan.safetensors", [])
    with pytest.raises(CheckpointError, match=r"non-finite .*vqvae.quantizer.codebook.weight"):
        load_weights(tmp_path / "nan.safetensors")


@pytest.mark.parametrize("version", [None, 0, 99])
def test_config_of_another_plugin_version_is_refused(saved, version):
    _, path = saved
    cfg = json.loads((path / "config.json").read_text())
    if version is None:
        del cfg["checkpoint_format"]  # an older plugin that did not write the field
    else:
        cfg["checkpoint_format"] = version
    (path / "config.json").write_text(json.dumps(cfg))
    # refused where lerobot-eval/-train parse the config (draccus wraps our ValueError), and at weight loading
    for load in ([PreTrainedConfig.from_pretrained] if version is not None else []) + [DiscretePolicy.from_pretrained]:
        with pytest.raises(Exception) as err:
            load(path)
        assert f"checkpoint_format={version}" in _messages(err.value)


def _messages(exc: BaseException | None) -> str:
    return "" if exc is None else f"{exc} | {_messages(exc.__cause__)}"


def _fake_run_checkpoint(run, step, policy):
    """The files lerobot-train writes into checkpoints/<step>/ (training state contents are stand-ins)."""
    d = run / "checkpoints" / f"{step:06d}"
    policy.save_pretrained(d / "pretrained_model")
    (d / "pretrained_model/train_config.json").write_text("{}")
    for rel in CHECKPOINT_FILES:
        f = d / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        if not f.exists():
            if rel.endswith(".json"):
                f.write_text(json.dumps({"step": step}))
            else:
                save_file({"x": torch.zeros(1)}, f)
    return d


def test_repair_last_points_at_the_newest_complete_checkpoint(saved, tmp_path):
    policy, _ = saved
    run = tmp_path / "run"
    for step in (2, 4, 6):
        _fake_run_checkpoint(run, step, policy)
    os.remove(run / "checkpoints/000006/training_state/training_step.json")  # killed while writing step 6
    assert not is_complete_checkpoint(run / "checkpoints/000006")
    # killed between LeRobot's unlink of `last` and its new symlink: no `last` at all
    assert repair_last_checkpoint(run).name == "000004"
    assert os.readlink(run / "checkpoints/last") == "000004"
    # a `last` that is complete is left alone
    (run / "checkpoints/last").unlink()
    (run / "checkpoints/last").symlink_to("000002")
    assert repair_last_checkpoint(run).name == "000002"
    # a `last` pointing at a half-written checkpoint is moved back
    (run / "checkpoints/last").unlink()
    (run / "checkpoints/last").symlink_to("000006")
    assert repair_last_checkpoint(run).name == "000004"


def test_repair_with_no_complete_checkpoint_removes_last(saved, tmp_path):
    policy, _ = saved
    run = tmp_path / "run"
    d = _fake_run_checkpoint(run, 2, policy)
    (d / "pretrained_model/model.safetensors").write_bytes(b"\x00" * 10)
    (run / "checkpoints/last").symlink_to("000002")
    assert repair_last_checkpoint(run) is None
    assert not (run / "checkpoints/last").is_symlink()
