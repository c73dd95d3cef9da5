"""Stands in for the Hugging Face Hub in end-to-end tests: `HfApi.create_repo` / `upload_folder` write what would be
uploaded into a local Hugging Face cache layout (`$FAKE_HUB_CACHE/models--user--repo/snapshots/<rev>/`), which
`HF_HUB_OFFLINE=1` loading then reads as if it had been downloaded. Only the network call is replaced: everything
LeRobot decides to upload goes through its real code path."""

import fnmatch
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import huggingface_hub

REVISION = "0" * 40


def _snapshot(repo_id: str) -> Path:
    repo_dir = Path(os.environ["FAKE_HUB_CACHE"]) / f"models--{repo_id.replace('/', '--')}"
    (repo_dir / "refs").mkdir(parents=True, exist_ok=True)
    (repo_dir / "refs" / "main").write_text(REVISION)
    snapshot = repo_dir / "snapshots" / REVISION
    snapshot.mkdir(parents=True, exist_ok=True)
    return snapshot


def create_repo(self, repo_id, **kwargs):
    _snapshot(repo_id)
    return SimpleNamespace(repo_id=repo_id)


def upload_folder(self, *, repo_id, folder_path, allow_patterns=None, ignore_patterns=None, **kwargs):
    allow = [allow_patterns] if isinstance(allow_patterns, str) else allow_patterns
    ignore = [ignore_patterns] if isinstance(ignore_patterns, str) else (ignore_patterns or [])
    snapshot = _snapshot(repo_id)
    for path in Path(folder_path).rglob("*"):
        rel = path.relative_to(folder_path).as_posix()
        if path.is_file() and (allow is None or any(fnmatch.fnmatch(rel, p) for p in allow)):
            if not any(fnmatch.fnmatch(rel, p) for p in ignore):
                (snapshot / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(path, snapshot / rel)
    return SimpleNamespace(repo_url=SimpleNamespace(url=f"https://huggingface.co/{repo_id}"), oid=REVISION)


def validate_card(self, repo_type=None):
    """The real one asks the Hub's validate-yaml endpoint."""


if os.environ.get("FAKE_HUB_CACHE"):
    huggingface_hub.HfApi.create_repo = create_repo
    huggingface_hub.HfApi.upload_folder = upload_folder
    huggingface_hub.RepoCard.validate = validate_card
