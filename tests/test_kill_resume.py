"""`examples/kill_resume.py` at a tiny size: SIGKILLed lerobot-train runs resume to the uninterrupted run's weights."""

import re
import subprocess
import sys
from pathlib import Path

from conftest import build_synthetic_dataset, tiny_cli_flags

SCRIPT = Path(__file__).parents[1] / "examples" / "kill_resume.py"


def test_killed_and_resumed_runs_end_with_the_uninterrupted_weights(tmp_path, text_encoder_path):
    # 48 frames > 8 steps x 4: the run stays inside its first epoch, where LeRobot 0.6.1's resume is sample-exact
    data = build_synthetic_dataset(tmp_path / "ds", ["observation.image"], n_episodes=4)
    train = [*tiny_cli_flags(text_encoder_path, vqvae_steps=4), "--dataset.repo_id=local/synthetic",
             f"--dataset.root={data}", "--steps=8", "--batch_size=4", "--save_freq=1", "--log_freq=1",
             "--num_workers=0", "--wandb.enable=false", "--seed=3"]
    proc = subprocess.run([sys.executable, str(SCRIPT), f"--work_dir={tmp_path / 'kr'}", "--kills=3", "--seed=0",
                           "--", *train], capture_output=True, text=True, timeout=1200)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert re.search(r"OK: 3 kills, final weights equal the uninterrupted run's", out)
    assert re.search(r"killed while writing checkpoint [1-3] \(stage 1\)", out)
    assert "killed after checkpoint 4, in step 5 (stage 2)" in out
