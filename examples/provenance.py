"""When, where and from which commit a result line was measured: the fields every harness script in `examples/`
records, in the words BENCHMARKS.md prints. Standard library only."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def utc_stamp(seconds: float | None = None) -> str:
    """Now, or `seconds` since the epoch (e.g. a file's mtime), as every result line's `date` field:
    "YYYY-MM-DD HH:MM UTC"."""
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(seconds))


def checkpoint_written(policy_path: str | Path) -> str:
    """When the weights in a `pretrained_model` folder were written (model.safetensors' mtime, as `utc_stamp`): a
    result measured on a checkpoint records it, so the report pairs it only with a success row recorded after it (a
    run folder trained again holds other weights than its recorded row scored)."""
    return utc_stamp((Path(policy_path) / "model.safetensors").stat().st_mtime)


def repo_commit() -> str:
    """This checkout's short HEAD commit, recorded with every result line."""
    return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()


def machine() -> str:
    """The machine a result line was measured on, e.g. "x86_64 AMD EPYC (AVX2), 2 cores, no GPU". Hosts of one
    machine class differ in CPU, and CPU speed with them (on 2026-12-18 an AVX2-only AMD EPYC trained Tier V ~2.7x
    slower than the rows of earlier sessions), so the CPU model and widest vector extension are part of it where
    Linux says."""
    arch = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    fields = {}
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    flags = set(fields.get("flags", "").split())
    simd = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else ""
    cpu = " ".join(filter(None, [arch, fields.get("model name", "")])) + (f" ({simd})" if simd else "")
    return f"{cpu}, {os.cpu_count()} cores, no GPU"
