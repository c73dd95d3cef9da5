"""Writing LeRobotDatasets all-or-nothing with LeRobot's own dataset writer."""

from __future__ import annotations

import logging
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from lerobot.datasets.lerobot_dataset import LeRobotDataset

COMPLETE_MARKER = ".complete"


def is_complete(root: str | Path) -> bool:
    """True when `root` holds a dataset written to the end by `write_dataset`."""
    return (Path(root) / COMPLETE_MARKER).is_file()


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
