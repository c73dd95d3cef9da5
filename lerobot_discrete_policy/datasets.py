"""Writing LeRobotDatasets all-or-nothing with LeRobot's own dataset writer."""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable, Iterable, Iterator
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


Attempts = Iterator[tuple[list[dict[str, Any]], bool]]


def write_expert_demonstrations(
    root: str | Path,
    repo_id: str,
    fps: int,
    features: dict[str, dict[str, Any]],
    instructions: dict[str, str],
    attempts: Callable[[int, str], Attempts],
    episodes: int,
    max_tries_per_episode: int,
    robot_type: str | None = None,
) -> dict[str, float]:
    """The scripted-expert demo generators' common loop: for each task of `instructions` (task -> instruction),
    draws attempts from `attempts(task_index, task)` (a generator of `(frames, success)` per seeded try, owning its
    env: it is closed once the task has its demos) until `episodes` succeeded, and writes the successful ones with
    `write_dataset`, each frame's `task` = the instruction. Returns the expert's success rate per task over every
    try; gives up (RuntimeError, nothing written) when a task needs more than `max_tries_per_episode * episodes`."""
    from tqdm import tqdm

    rates: dict[str, float] = {}
    n_frames, start = 0, time.perf_counter()

    def episodes_of_all_tasks() -> Iterator[Iterator[dict[str, Any]]]:
        nonlocal n_frames
        for task_idx, (task, instruction) in enumerate(instructions.items()):
            tries = attempts(task_idx, task)
            kept = tried = 0
            try:
                with tqdm(total=episodes, desc=f"{task} demos") as bar:
                    while kept < episodes:
                        if tried >= max_tries_per_episode * episodes:
                            raise RuntimeError(f"The {task} expert succeeded only {kept}/{tried} times; giving up.")
                        frames, ok = next(tries)
                        tried += 1
                        if ok:
                            kept += 1
                            n_frames += len(frames)
                            bar.update(1)
                            yield ({**f, "task": instruction} for f in frames)
            finally:
                tries.close()
            rates[task] = kept / tried

    write_dataset(root, repo_id, fps, features, episodes_of_all_tasks(), robot_type)
    elapsed = time.perf_counter() - start
    print(f"{n_frames} frames in {elapsed:.0f} s ({n_frames / elapsed:.0f} frames/s including dataset writing)")
    return rates


def demos_cli(root: Path, generate: Callable[[], dict[str, float]]) -> None:
    """The demo generators' command line: a complete dataset at `root` is kept, anything else there is refused,
    otherwise `generate()` writes it and the expert's success per task is printed."""
    if is_complete(root):
        print(f"{root} already holds a complete dataset; nothing to do (delete it to regenerate).")
        return
    if root.exists():
        raise SystemExit(f"{root} exists but is not a complete dataset written by this tool; remove it.")
    for task, rate in generate().items():
        print(f"expert success {task}: {rate:.0%}")
    print(f"dataset written to {root}")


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
