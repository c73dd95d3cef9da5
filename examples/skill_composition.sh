#!/usr/bin/env bash
# Skill composition (paper §Skill Composition): give a trained policy one instruction composed from two training
# instructions, "<A> and then <b>", in the scene of task A and in the scene of task B, and report each scene's
# own success. The instruction was never seen in training (the policy logs that once and acts on its embedding).
#   CKPT=outputs/main_job/train/checkpoints/last/pretrained_model TASK_A=button-press-topdown-v3 \
#   TASK_B=drawer-close-v3 bash examples/skill_composition.sh
# A state-only (Tier S) checkpoint: CAMERAS= ENV_STATE=true.
set -euo pipefail
cd "$(dirname "$0")/.."
export HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl}
CKPT=${CKPT:-outputs/main_job/train/checkpoints/last/pretrained_model}
TASK_A=${TASK_A:-button-press-topdown-v3}
TASK_B=${TASK_B:-drawer-close-v3}
CAMERAS=${CAMERAS-corner2,corner3}
ENV_STATE=${ENV_STATE:-false}
IMAGE_SIZE=${IMAGE_SIZE:-64}
EPISODES=${EPISODES:-10}
OUT=${OUT:-outputs/skill_composition}
INSTRUCTION=$(python - "$TASK_A" "$TASK_B" <<'PY'
import sys
from lerobot.envs.metaworld import TASK_DESCRIPTIONS
a, b = (TASK_DESCRIPTIONS[t] for t in sys.argv[1:])
print(f"{a} and then {b[0].lower()}{b[1:]}")
PY
)
echo "Composed instruction: \"$INSTRUCTION\""
rm -rf "$OUT"
lerobot-eval --policy.path="$CKPT" --env.type=metaworld_cameras --env.task="$TASK_A,$TASK_B" \
  --env.cameras="[$CAMERAS]" --env.image_size="$IMAGE_SIZE" --env.environment_state="$ENV_STATE" \
  --env.episode_length=150 --env.instruction="$INSTRUCTION" \
  --eval.n_episodes="$EPISODES" --eval.batch_size=5 --eval.use_async_envs=false --seed=1000 --output_dir="$OUT"
echo "Success of each scene's own task under the composed instruction:"
python examples/success_table.py "$OUT/eval_info.json"
python - "$OUT" "$INSTRUCTION" "$CKPT" "$TASK_A" "$TASK_B" <<'PY'
import json, sys
sys.path.insert(0, "examples")
from provenance import checkpoint_written, utc_stamp
out, instruction, ckpt, a, b = sys.argv[1:]
info = json.load(open(f"{out}/eval_info.json"))
summary = {"instruction": instruction, "checkpoint": ckpt, "checkpoint_written": checkpoint_written(ckpt),
           "scenes": [a, b],
           "success": {t: m["pc_success"] for t, m in info["per_group"].items()},
           "date": utc_stamp()}
json.dump(summary, open(f"{out}/skill_composition.json", "w"), indent=1)
PY
echo "wrote $OUT/skill_composition.json"
