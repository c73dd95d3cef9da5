"""When, where and from which commit a result line was measured: the fields every harness script in `examples/`
records, in the words BENCHMARKS.md prints. Standard library only."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def utc_stamp() -> str:
    """Now, as every result line's `date` field: "YYYY-MM-DD HH:MM UTC"."""
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())


def repo_commit() -> str:
    """This checkout's short HEAD commit, recorded with every result line."""
    return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()


def machine() -> str:
    """The machine a result line was measured on."""
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, no GPU"
