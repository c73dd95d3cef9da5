#!/usr/bin/env bash
# LIBERO (`--env.type=libero`) in an environment of its own: hf-libero pins mujoco<3.4 while this plugin (and
# metaworld 3.0.0, gym-aloha) run on mujoco 3.8.1, so LIBERO cannot share .venv. This builds $LIBERO_VENV, which
# sees everything in .venv (torch, lerobot, this plugin: one site.addsitedir line) but shadows MuJoCo with 3.3.x and
# adds robosuite 1.4.0, bddl and hf-libero, then resets one LIBERO task through LeRobot's own LiberoEnv config, the
# code path lerobot-eval takes. On this development machine the reset fails: LIBERO's scene and object meshes are
# not in the hf-libero wheel, it fetches them at first use from the Hugging Face Hub dataset lerobot/libero-assets,
# and the Hub cannot be reached here (README, "Dataset layouts users bring").
set -euo pipefail
cd "$(dirname "$0")/.."
LIBERO_VENV=${LIBERO_VENV:-outputs/libero_venv}
SUITE=${SUITE:-libero_object}
MAIN_SITE=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")

if [ ! -x "$LIBERO_VENV/bin/python" ]; then
  "$(.venv/bin/python -c 'import sys; print(sys._base_executable)')" -m venv "$LIBERO_VENV"
  site=$("$LIBERO_VENV/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  # A .pth line runs at start-up: .venv's packages come after this venv's own, so mujoco 3.3 wins.
  echo "import site; site.addsitedir('$MAIN_SITE')" > "$site/zz_main_venv.pth"
  "$LIBERO_VENV/bin/pip" install --quiet 'mujoco>=3.0,<3.4' robosuite==1.4.0 bddl==1.0.1 'hydra-core>=1.2,<1.4' \
    easydict thop termcolor future
  "$LIBERO_VENV/bin/pip" install --quiet --no-deps hf-libero
fi

# LIBERO writes the paths of its files to $LIBERO_CONFIG_PATH/config.yaml on first import (default ~/.libero):
# keep it with this venv so another LIBERO install's paths are never read.
LIBERO_CONFIG_PATH=$LIBERO_VENV/libero_config MUJOCO_GL=${MUJOCO_GL:-egl} "$LIBERO_VENV/bin/python" - "$SUITE" <<'EOF'
import sys

import mujoco
from lerobot.envs.configs import LiberoEnv

suite = sys.argv[1]
print(f"mujoco {mujoco.__version__} from {mujoco.__file__}")
envs = LiberoEnv(task=suite, task_ids=[0], observation_height=64, observation_width=64).create_envs(n_envs=1)
try:
    obs, _ = envs[suite][0].reset(seed=0)
except FileNotFoundError as e:
    from libero.libero import get_libero_path

    sys.exit(f"LIBERO cannot build its scene: {e.filename} is missing. hf-libero ships no meshes; it downloads "
             f"them at first use from the Hub dataset lerobot/libero-assets into {get_libero_path('assets')}.")
print(f"LIBERO {suite} task 0 reset: observation keys {sorted(obs)}")
EOF
