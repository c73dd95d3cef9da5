"""The speed harness's command-line parsing (its measurements are benchmarks, not tests)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import benchmark_speed  # noqa: E402


def test_setup_lists_split_only_at_a_comma_without_a_space():
    names = "discrete (paper size + DDIM-5 + int8_inference, whole chunk executed),diffusion (default, DDPM-100),act"
    assert benchmark_speed.setup_names(names) == [
        "discrete (paper size + DDIM-5 + int8_inference, whole chunk executed)", "diffusion (default, DDPM-100)", "act"]


def test_every_setup_the_report_lists_is_a_setup_of_the_harness():
    """The report finds speed rows by setup name; a setup renamed in one script only would drop its rows silently.
    (`setups()` itself writes random model files, so its names are read from the source.)"""
    import benchmark_report

    listed = [*benchmark_report.INFERENCE_SETUPS, "discrete (paper size)", "act (default)",
              "diffusion (default, DDPM-100)", "discrete (paper size + ResNet18)"]
    source = Path(benchmark_speed.__file__).read_text()
    assert [name for name in listed if f'"{name}": (' not in source] == []
