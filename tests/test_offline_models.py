"""The offline stand-in models are written completely or not at all, also by two harnesses started at once."""

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# Imported here, not first inside the two threads: transformers' lazy module is not safe to import from two at once.
from transformers import CLIPConfig, CLIPModel, CLIPTokenizer  # noqa: F401

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from offline_models import _publish, _staging_dir, make_random_clip  # noqa: E402


def test_publish_keeps_the_first_writer_and_discards_the_second(tmp_path):
    path = tmp_path / "random-clip-small"
    first, second = _staging_dir(path), _staging_dir(path)
    assert first != second  # each writer stages in its own folder
    (first / "model.safetensors").write_text("first")
    (second / "model.safetensors").write_text("second")
    _publish(first, path)
    _publish(second, path)
    assert (path / "model.safetensors").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["random-clip-small"]


def test_two_concurrent_makers_of_one_clip_both_return_a_complete_model(tmp_path):
    path = tmp_path / "random-clip-small"
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda _: make_random_clip(path, image_size=28), range(2)))
    assert results == [path, path]
    assert {"model.safetensors", "config.json", "vocab.json"} <= {p.name for p in path.iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["random-clip-small"]
