"""Writing LeRobotDatasets all-or-nothing with LeRobot's own dataset writer."""

from __future__ import annotations

import logging
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

COMPLETE_MARKER = ".complete"


def is_complete(root: str | Path) -> bool:
    """True when `root` holds a dataset written to the end by `write_dataset`."""
    return (Path(root) / COMPLETE_MARKER).is_file()


def resize_frame(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 -> (*size, 3) uint8 with the antialiased bilinear resize the policy applies to eval frames
    (`--policy.resize_images_to`), so frames stored downsampled match what the policy sees of full-size ones."""
    import torch

    from .observation_encoder import resize_images

    t = resize_images(torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].float() / 255.0, tuple(size))
    return (t[0].permute(1, 2, 0).clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def write_dataset(
    root: str | Path,
    repo_id: str,
    fps: int,
    features: dict[str, dict[str, Any]],
    episodes: Iterable[Iterator[dict[str, Any]]],
    robot_type: str | None = None,
    use_videos: bool = False,
) -> Path:
    """Writes `episodes` (each an iterator of frames for `add_frame`, with a `task` string) as a v3 dataset.

    The dataset is built in a sibling `<root>.partial` folder and moved to `root` only after `finalize()`, with a
    `.complete` marker, so an interrupted run never leaves something at `root` that looks like a dataset.
    An existing complete dataset at `root` is refused; a leftover `.partial` is discarded.
    """
    root = Path(root)
    if root.exists():
        raise FileExistsError(f"{root} already exists; remove it or choose another --root.")
    partial = root.with_name(root.name + ".partial")
    if partial.exists():
        logging.warning("Discarding the incomplete dataset %s left by an interrupted run; starting clean.", partial)
        shutil.rmtree(partial)
    partial.parent.mkdir(parents=True, exist_ok=True)
    ds = LeRobotDataset.create(repo_id, fps, features, root=partial, robot_type=robot_type, use_videos=use_videos)
    try:
        for episode in episodes:
            n = 0
            for frame in episode:
                ds.add_frame(frame)
                n += 1
            if n:
                ds.save_episode()
    finally:
        ds.finalize()
    (partial / COMPLETE_MARKER).touch()
    partial.rename(root)
    return root


def refuse_non_finite(meta: Any, keys: Iterable[str]) -> None:
    """Raises ValueError naming the key and episodes when a dataset's `keys` hold NaN/Inf values.

    `meta` is a `LeRobotDatasetMetadata`. Its aggregate stats are non-finite exactly when some frame is; the
    per-episode stats LeRobot stores under `meta/episodes/` then tell which episodes.
    """
    import numpy as np
    import pandas as pd

    stats = meta.stats or {}
    bad_keys = [
        k for k in keys if k in stats and not all(np.isfinite(np.asarray(stats[k][s])).all() for s in ("min", "max"))
    ]
    if not bad_keys:
        return
    episodes: dict[str, list[int]] = {}
    files = sorted(Path(meta.root, "meta", "episodes").glob("**/*.parquet"))
    if files:
        table = pd.concat([pd.read_parquet(f) for f in files])
        for k in bad_keys:
            cols = [c for c in (f"stats/{k}/min", f"stats/{k}/max") if c in table]
            finite = table[cols].apply(lambda row: all(np.isfinite(np.asarray(v)).all() for v in row), axis=1)
            episodes[k] = sorted(int(e) for e in table.loc[~finite, "episode_index"])
    detail = "; ".join(f"'{k}' in episodes {episodes.get(k, 'unknown')}" for k in bad_keys)
    raise ValueError(
        f"Dataset {meta.repo_id} ({meta.root}) holds NaN/Inf values: {detail}. Training on them would make the "
        "normalization stats and every loss NaN; drop or fix those episodes (e.g. lerobot-edit-dataset "
        "--operation.type=delete_episodes) first."
    )
