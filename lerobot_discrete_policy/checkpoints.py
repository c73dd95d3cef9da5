"""Checkpoints that are complete, untampered and of a version this plugin reads — or refused.

Weights are written by `safetensors` (no pickle: loading never executes code) with a header that records the
checkpoint format, a SHA-256 digest of every tensor and the instructions the policy was trained on. Loading
re-computes the digest, so a truncated or edited `model.safetensors` is refused with the file named instead of
acting with corrupted weights.

`lerobot-train` writes each checkpoint into `checkpoints/<step>/` and only then points `checkpoints/last` at it,
so a run killed mid-write leaves `last` on the previous, complete checkpoint. The one gap is the instant between
LeRobot removing the old `last` link and creating the new one; `repair_last_checkpoint` (also
`python -m lerobot_discrete_policy.checkpoints <output_dir>`) re-points `last` at the newest complete checkpoint.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file
from torch import Tensor

# Bump when the meaning of saved weights or config fields changes; older checkpoints are then refused.
CHECKPOINT_FORMAT = 1
FORMAT_KEY = "discrete_policy_checkpoint_format"
DIGEST_KEY = "tensors_sha256"
INSTRUCTIONS_KEY = "training_instructions"

# What lerobot-train writes into every checkpoint directory (LeRobot 0.6.1 layout).
CHECKPOINT_FILES = (
    "pretrained_model/config.json",
    "pretrained_model/model.safetensors",
    "pretrained_model/train_config.json",
    "training_state/optimizer_param_groups.json",
    "training_state/optimizer_state.safetensors",
    "training_state/rng_state.safetensors",
    "training_state/training_step.json",
)


class CheckpointError(ValueError):
    """A checkpoint that is incomplete, corrupted, tampered with or from an incompatible plugin version."""


def tensors_digest(state_dict: dict[str, Tensor]) -> str:
    """SHA-256 over every tensor's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.view(-1).view(torch.uint8).numpy())
    return h.hexdigest()


def save_weights(state_dict: dict[str, Tensor], path: str | Path, instructions: list[str]) -> None:
    """Writes `model.safetensors` with the format, digest and training instructions in its header."""
    tensors = {k: v.detach().contiguous() for k, v in state_dict.items()}
    metadata = {
        "format": "pt",
        FORMAT_KEY: str(CHECKPOINT_FORMAT),
        DIGEST_KEY: tensors_digest(tensors),
        INSTRUCTIONS_KEY: json.dumps(sorted(instructions)),
    }
    save_file(tensors, str(path), metadata=metadata)


def load_weights(path: str | Path, device: str = "cpu") -> tuple[dict[str, Tensor], list[str]]:
    """Reads and verifies `model.safetensors` -> (state dict, training instructions).

    Refuses (CheckpointError, naming the file) a file that does not parse or is truncated, one written by another
    checkpoint format, one whose tensors do not match the recorded digest, and one holding NaN/Inf weights.
    """
    path = Path(path)
    try:
        with safe_open(str(path), framework="pt", device=device) as f:
            metadata = f.metadata() or {}
            state_dict = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open is not a dict)
    except (SafetensorError, OSError) as e:
        raise CheckpointError(f"{path} is not a readable safetensors file (truncated or corrupted?): {e}") from e
    found = metadata.get(FORMAT_KEY)
    if found != str(CHECKPOINT_FORMAT):
        raise CheckpointError(
            f"{path} was written with Discrete Policy checkpoint format {found or 'unknown (none recorded)'}; this "
            f"version of lerobot_policy_discrete reads format {CHECKPOINT_FORMAT}. Use the plugin version that "
            "wrote it, or retrain."
        )
    if tensors_digest(state_dict) != metadata.get(DIGEST_KEY):
        raise CheckpointError(f"{path}: the weights do not match the digest recorded when they were saved (tampered?).")
    bad = sorted(k for k, v in state_dict.items() if v.is_floating_point() and not torch.isfinite(v).all())
    if bad:
        raise CheckpointError(f"{path} holds non-finite (NaN/Inf) values in {bad}.")
    return state_dict, json.loads(metadata.get(INSTRUCTIONS_KEY, "[]"))


def check_config_format(config_file: str | Path) -> None:
    """Refuses a `config.json` that records no or another `checkpoint_format` than this plugin writes.

    (LeRobot fills fields missing from a config.json with today's defaults, which would silently change an old
    policy; the raw file tells whether the field was there.)
    """
    with open(config_file) as f:
        found = json.load(f).get("checkpoint_format")
    if found != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{config_file} records checkpoint_format={found!r}; this version of lerobot_policy_discrete reads "
            f"checkpoint_format={CHECKPOINT_FORMAT}. It was written by an incompatible version of the plugin."
        )


def is_complete_checkpoint(checkpoint_dir: str | Path) -> bool:
    """True when every file lerobot-train writes is there and the policy weights verify."""
    d = Path(checkpoint_dir)
    if not all((d / rel).is_file() for rel in CHECKPOINT_FILES):
        return False
    try:
        for rel in CHECKPOINT_FILES:
            if rel.endswith(".json"):
                json.loads((d / rel).read_text())
        load_weights(d / "pretrained_model/model.safetensors")
        with safe_open(str(d / "training_state/optimizer_state.safetensors"), framework="pt"):
            pass
    except (CheckpointError, SafetensorError, ValueError, OSError):
        return False
    return True


def repair_last_checkpoint(output_dir: str | Path) -> Path | None:
    """Points `<output_dir>/checkpoints/last` at the newest complete checkpoint; returns it (None if there is none).

    A `last` that already resolves to a complete checkpoint is left alone.
    """
    checkpoints = Path(output_dir) / "checkpoints"
    last = checkpoints / "last"
    if last.exists() and is_complete_checkpoint(last):
        return last.resolve()
    steps = sorted((p for p in checkpoints.glob("[0-9]*") if p.is_dir()), key=lambda p: int(p.name), reverse=True)
    newest = next((p for p in steps if is_complete_checkpoint(p)), None)
    if last.is_symlink() or last.exists():
        last.unlink()
    if newest is None:
        return None
    tmp = checkpoints / ".last.tmp"
    if tmp.is_symlink():
        tmp.unlink()
    tmp.symlink_to(newest.name)
    os.replace(tmp, last)  # atomic: `last` is never absent once this runs
    logging.warning("Pointed %s at %s, the newest complete checkpoint.", last, newest.name)
    return newest


def main() -> None:
    parser = argparse.ArgumentParser(description="Re-point checkpoints/last at the newest complete checkpoint.")
    parser.add_argument("output_dir", type=Path, help="the --output_dir of a lerobot-train run")
    args = parser.parse_args()
    newest = repair_last_checkpoint(args.output_dir)
    if newest is None:
        raise SystemExit(f"No complete checkpoint under {args.output_dir / 'checkpoints'}; start the run anew.")
    print(f"{args.output_dir / 'checkpoints' / 'last'} -> {newest.name}")


if __name__ == "__main__":
    main()
