"""Writes BENCHMARKS.md (and its plots, and the README's copy of the headline rows) from the measured results.

    python examples/benchmark_report.py --success outputs/bench/tier_s/results.jsonl \
        --speed outputs/bench/speed.jsonl --latents examples/figures/tier_s_mt10_latents.json \
        [--speed_before outputs/bench/speed_before.jsonl]   # the same setups at an older commit (before/after)

Every number in BENCHMARKS.md comes from those files (written by examples/benchmark_success.py,
examples/benchmark_speed.py and `python -m lerobot_discrete_policy.latent_space`); nothing is typed by hand. The
measured JSON lines are copied to examples/results/ so the tables can be regenerated from the repository alone.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import shutil
import statistics
from collections import Counter, defaultdict
from datetime import datetime
from pathlib import Path

from provenance import REPO
from run_layout import PLAIN, Demos, demos_label, legacy_run_folder, row_demos, run_folder, tier_dir

RESULTS = REPO / "examples" / "results"
FIGURES = REPO / "examples" / "figures"
PEER_NOTES = {
    "discrete": "this plugin, CPU flag set (epsilon prediction, the paper's objective)",
    "discrete:x0": "CPU flag set + `--policy.prediction_type=sample` (the denoiser predicts z_0)",
    "discrete:x0_lr1e3": "as `discrete:x0` + `--policy.optimizer_lr=1e-3`: stage 1 (the VQ-VAE) learns at 1e-3, not "
                         "3e-4 (the denoiser's stays 1e-3)",
    "discrete:x0_no_restarts": "as `discrete:x0` + `--policy.dead_code_threshold=0` (no dead-code restarts)",
    "discrete:x0_exec4": "as `discrete:x0` + `--policy.n_action_steps=4`: re-plans every 4 actions, not 8",
    "discrete:x0_s1half": "as `discrete:x0` with `--policy.vqvae_steps` half the steps, not a third: half of "
                          "training is stage 1 (the VQ-VAE)",
    "discrete:x0_s1half_aug": "as `discrete:x0_s1half` + `--dataset.image_transforms.enable=true`: LeRobot's own "
                              "image augmentation (per sample up to 3 of brightness, contrast, saturation, hue, "
                              "sharpness and a small affine shift); the peers' rows train without it",
    "discrete:x0_s1twothirds": "as `discrete:x0` with `--policy.vqvae_steps` two thirds of the steps: the vision "
                               "backbone trains only in stage 1 (stage 2 freezes it), so on cameras stage 1 gets "
                               "more of the budget",
    "discrete:x0_s1twothirds_flat": "as `discrete:x0_s1twothirds` + `--policy.denoiser_image_condition=flatten`: "
                                    "the denoiser reads each camera's whole feature map (flattened, projected by a "
                                    "linear layer trained in stage 2), not its average over positions",
    "discrete:x0_s1fourfifths_flat": "as `discrete:x0_s1twothirds_flat` with `--policy.vqvae_steps` four fifths of "
                                     "the steps",
    "discrete:x0_sep": "as `discrete:x0` + `--policy.separate_denoiser_encoder=true` (the denoiser's own observation "
                       "encoder, backbone included, trains in stage 2; at this row's commit it started from random "
                       "weights, since f73e3df from a copy of the stage-1 encoder)",
    "discrete:x0_s1twothirds_flat_sep": "as `discrete:x0_s1twothirds_flat` + "
                                        "`--policy.separate_denoiser_encoder=true`: the denoiser reads its own copy of "
                                        "the trained stage-1 observation encoder, fine-tuned in stage 2 (the decoder "
                                        "keeps the frozen original)",
    "discrete:x0_s1half_flat_sep": "as `discrete:x0_s1twothirds_flat_sep` with `--policy.vqvae_steps` half the "
                                   "steps: the copied encoder keeps training in stage 2, so stage 1 gets less",
    "discrete:x0_s1fourfifths_flat_sep": "as `discrete:x0_s1twothirds_flat_sep` with `--policy.vqvae_steps` four "
                                         "fifths of the steps",
    "discrete:x0_s1half_sep": "as `discrete:x0_s1half` + `--policy.separate_denoiser_encoder=true`: the denoiser "
                              "reads its own copy of the trained stage-1 observation encoder, fine-tuned in stage 2",
    "discrete:x0_s1twothirds_sep": "as `discrete:x0_s1half_sep` with `--policy.vqvae_steps` two thirds of the "
                                   "steps: stage 1's L1 still falls at the half-way switch",
    "discrete:x0_s1half_sep_lr1e3": "as `discrete:x0_s1half_sep` + `--policy.optimizer_lr=1e-3` (stage 1 and the "
                                    "copied encoder at the denoiser's rate, not 3e-4)",
    "discrete:x0_s1third_sep_lr1e3": "as `discrete:x0_s1half_sep_lr1e3` with `--policy.vqvae_steps` a third of the "
                                     "steps, so stage 2 gets two thirds (tried because on `medium` the error "
                                     "tables show stage 2's codes, not stage 1's L1, limiting)",
    "discrete:x0_s1half_sep_lr1e3_trail2": "as `discrete:x0_s1half_sep_lr1e3` + `--policy.ddim_timestep_spacing="
                                           "trailing --policy.num_inference_steps=2` (inference only: DDIM starts at "
                                           "the last training timestep, 2 steps; trained with the base's flags)",
    "discrete:x0_s1half_sep_lr1e3_trail2_cb1024": "as `discrete:x0_s1half_sep_lr1e3_trail2` + "
                                                  "`--policy.codebook_size=1024` (the paper's codebook, not the CPU "
                                                  "set's 256: is the codebook what limits placement precision, "
                                                  "e.g. assembly-v3's nut on its peg?)",
    "discrete:x0_s1half_sep_lr1e3_trail2_nl1": "as `discrete:x0_s1half_sep_lr1e3_trail2` + `--policy.n_latent=1` "
                                               "(one code per chunk: Tier V's `_nl1`, on state)",
    "discrete:x0_s1half_sep_lr1e3_trail2_ftdec": "as `discrete:x0_s1half_sep_lr1e3_trail2` + "
                                                 "`--policy.finetune_decoder_on_samples=true` (stage 2 fine-tunes a "
                                                 "copy of the decoder on the codes the denoiser samples, as "
                                                 "inference gives it them; the paper freezes the decoder)",
    "discrete:x0_s1twothirds_flat_sep_nl1_ftdec": "as `discrete:x0_s1twothirds_flat_sep_nl1` + "
                                                  "`--policy.finetune_decoder_on_samples=true` (Tier S's `_ftdec`, "
                                                  "on cameras)",
    "discrete:x0_s1twothirds_flat_sep_lr1e3": "as `discrete:x0_s1twothirds_flat_sep` + `--policy.optimizer_lr=1e-3` "
                                              "(stage 1 and the copied encoder at the denoiser's rate, not 3e-4: "
                                              "Tier S's headline change, on cameras)",
    "discrete:x0_s1twothirds_flat_sep_lr1e3_enc3e4": "as `discrete:x0_s1twothirds_flat_sep` + "
                                                     "`--policy.optimizer_lr=1e-3 "
                                                     "--policy.optimizer_lr_denoiser_encoder=3e-4`: only stage 1 at "
                                                     "1e-3, the copied encoder kept at 3e-4",
    "discrete:x0_s1twothirds_flat_sep_enclr": "as `discrete:x0_s1twothirds_flat_sep` + "
                                              "`--policy.optimizer_lr_denoiser_encoder=1e-3`: the copied encoder "
                                              "is fine-tuned at the denoiser's learning rate, not stage 1's 3e-4",
    "discrete:x0_s1twothirds_flat_sep_enclr1e4": "as `discrete:x0_s1twothirds_flat_sep` + "
                                                 "`--policy.optimizer_lr_denoiser_encoder=1e-4`: the copied encoder "
                                                 "is fine-tuned at a third of stage 1's 3e-4",
    "discrete:x0_s1twothirds_flat_sep_s1cos": "as `discrete:x0_s1twothirds_flat_sep` + "
                                              "`--policy.scheduler_stage1_decay=cosine`: stage 1's learning rate "
                                              "decays to 0 by its end instead of staying at its peak, so the frozen "
                                              "VQ-VAE and the copied encoder are settled weights",
    "discrete:x0_s1twothirds_flat_sep_cb128": "as `discrete:x0_s1twothirds_flat_sep` + "
                                              "`--policy.codebook_size=128` (the CPU set's 256 halved): fewer codes "
                                              "for the denoiser to tell apart from the cameras",
    "discrete:x0_s1twothirds_flat_sep_cb64": "as `discrete:x0_s1twothirds_flat_sep` + `--policy.codebook_size=64`",
    "discrete:x0_s1twothirds_flat_sep_nl1": "as `discrete:x0_s1twothirds_flat_sep` + `--policy.n_latent=1` (one "
                                            "code per chunk, not 8: the codes can no longer carry the whole chunk, "
                                            "so the VQ-VAE decoder, and with it the encoder stage 2 copies, must "
                                            "read the cameras more; and one code is fewer for the denoiser to get "
                                            "right)",
    "discrete:x0_s1twothirds_flat_sep_nl2": "as `discrete:x0_s1twothirds_flat_sep` + `--policy.n_latent=2` (two "
                                            "codes per chunk: between `_nl1`'s one and the paper's 8)",
    "discrete:x0_s1twothirds_flat_sep_nl1_cb64": "as `discrete:x0_s1twothirds_flat_sep_nl1` + "
                                                 "`--policy.codebook_size=64` (the CPU set's 256 quartered): with one "
                                                 "code per chunk, fewer chunk shapes for the denoiser to tell apart, "
                                                 "and more left to the decoder's reading of the cameras",
    "discrete:x0_s1twothirds_flat_sep_nl1_cb32": "as `discrete:x0_s1twothirds_flat_sep_nl1_cb64` with "
                                                 "`--policy.codebook_size=32`: does halving the codes again go on "
                                                 "helping?",
    "discrete:x0_s1all_flat_sep_nl1_joint1000": "as `discrete:x0_s1twothirds_flat_sep_nl1` with "
                                                "`--policy.vqvae_steps=1500 --policy.denoiser_start_step=1000`: "
                                                "the denoiser and its copied encoder start at the same step, and "
                                                "stage 1 (the decoder and the encoder it reads the cameras with) "
                                                "trains on beside them to the end, as ACT's whole budget trains "
                                                "its one network (overlapping stages, not in the paper)",
    "discrete:x0_s1twothirds_flat_sep_trail2": "as `discrete:x0_s1twothirds_flat_sep` + "
                                               "`--policy.ddim_timestep_spacing=trailing "
                                               "--policy.num_inference_steps=2` (inference only, as Tier S's "
                                               "`_trail2`; trained with the base's flags)",
    "discrete:x0_s1twothirds_flat_sep_ema": "as `discrete:x0_s1twothirds_flat_sep` + `--policy.denoiser_ema=true`: "
                                            "predicts with an EMA of the stage-2 weights (Diffusion Policy's "
                                            "warm-up decay, power 0.75), not the last step's",
    "discrete:x0_s1all_flat_joint500": "as `discrete:x0_s1twothirds_flat` with `--policy.vqvae_steps=1500 "
                                       "--policy.denoiser_start_step=500`: stage 1 trains to the end and the "
                                       "denoiser from step 500 beside it, its loss training the shared observation "
                                       "encoder too (overlapping stages, not in the paper)",
    "diffusion": "no language input",
    "act": "no language input",
    "act:lr1e4": "no language input; `--policy.optimizer_lr=1e-4 --policy.optimizer_lr_backbone=1e-4` instead of "
                 "LeRobot's default 1e-5 for both (our rows train at 3e-4 / 1e-3: a check that the margin is not "
                 "ACT's untuned learning rate)",
    "act:lr3e4": "no language input; `--policy.optimizer_lr=3e-4 --policy.optimizer_lr_backbone=3e-4` (our stage-1 "
                 "learning rate): is 1e-4 ACT's best?",
    "act:lr1e3": "no language input; `--policy.optimizer_lr=1e-3 --policy.optimizer_lr_backbone=1e-3`: is 3e-4 "
                 "ACT's best?",
    "multi_task_dit": "random-weight CLIP text encoder; full 39-D state as observation.state",
    "multi_task_dit:lr1e4": "random-weight CLIP text encoder; full 39-D state as observation.state; "
                            "`--policy.optimizer_lr=1e-4` instead of LeRobot's default 2e-5 (as `act:lr1e4`: is the "
                            "margin its untuned learning rate?)",
}
# Tier V gives every policy the same two cameras and 4-D state; where that changes what a peer is given, say so.
TIER_V_NOTES = {
    "multi_task_dit": "random-weight small CLIP for text and images (the 7/8 crop in 7 x 7 patches; its vision tower "
                      "at LeRobot's default 0.1 x LR); the 4-D state",
}
README_START, README_END = "<!-- benchmarks:start -->", "<!-- benchmarks:end -->"
ABLATION_PREFIX, ABLATION_BASE = "discrete:ablation_", "discrete:x0"
# Ours in the headline table, per tier (the nested-set tables and plot are Tier S): the variant with the best record on
# that tier in the variant table (not ahead of its base on every set; a variant that is only level with it on the same
# seeds, like Tier V's `_enclr1e4` and `_cb128` (47.0 over 3 seeds, 42.6 over 5 like its base), does not replace it).
# Tier S: half of the short CPU budgets in stage 1, the denoiser's own copy of the stage-1 encoder and stage-1 learning
# rate 1e-3 (ahead of 3e-4 on every Tier S set both ran on, as ACT was re-tuned to its best of 1e-5..1e-3; on Tier V's
# cameras 1e-3 was behind), sampled with 2 DDIM steps from the last training timestep (`_trail2`, inference only: on 3
# seeds of all 11 Tier S pairs it meets the target on 8 where its base, trained with the same flags and sampled with 10
# leading steps, meets it on 4; on Tier V's cameras it was 2.6 points behind its base, within the seeds' spread), with
# stage 2 also fine-tuning a copy of the decoder on the codes the denoiser samples (`_ftdec`: on 3 or more seeds of all
# 11 Tier S pairs it meets the target on 10 where `_trail2` meets it on 8; ahead of `_trail2` on 10, beyond two standard
# errors on 6, and behind on `reach-v3,push-v3` at 800 steps, -10.0 within the spread; it is not inference only, so the
# horizon tables show `_trail2`'s checkpoints, see `EARLIER_HEADLINES`); Tier V: the same copy, two thirds in stage 1,
# the cameras' whole feature maps, one latent token per chunk (`_nl1`: over `_flat_sep`, +9.4 at 1500 steps on 5 seeds
# each, beyond two standard errors, and +2.0 at 3000 on 3 seeds each, within the spread; two tokens were level with 8,
# and on Tier S's state one token was level with 8). 64 codes instead of 256 (`_nl1_cb64`) are level with `_nl1` (+1.4
# on the same 5 seeds at 1500, +0.7 on 3 at 3000; on its first 3 seeds it had led by +4.3), and 32 were behind 64,
# within the spread. Each was picked on the same evaluation episodes it is reported on (no held-out selection), so its
# margin leans high. The ablations and variants stay measured against `ABLATION_BASE` or their `VARIANT_BASES`.
HEADLINE = {"S": "discrete:x0_s1half_sep_lr1e3_trail2_ftdec", "V": "discrete:x0_s1twothirds_flat_sep_nl1"}
# Variants that change only inference flags, and the policy whose training flags they share: where only that one's
# checkpoints were measured at other settings, its rows stand for the variant's training.
INFERENCE_ONLY_OF = {"discrete:x0_s1half_sep_lr1e3_trail2": "discrete:x0_s1half_sep_lr1e3",
                     "discrete:x0_s1twothirds_flat_sep_trail2": "discrete:x0_s1twothirds_flat_sep"}
# Headlines a tier had before its present one. The execution-horizon runs (examples/benchmark_inference.py) were
# measured on their checkpoints: where the headline has no horizon rows, the horizon tables show the earlier one
# (each table names the policy it shows) rather than nothing.
EARLIER_HEADLINES = {"S": ("discrete:x0_s1half_sep_lr1e3_trail2",)}
# A variant built on another variant is measured against that one (one change at a time), the rest against
# `ABLATION_BASE`.
VARIANT_BASES = {"discrete:x0_s1twothirds_flat": "discrete:x0_s1twothirds",
                 "discrete:x0_s1fourfifths_flat": "discrete:x0_s1twothirds_flat",
                 "discrete:x0_s1twothirds_flat_sep": "discrete:x0_s1twothirds_flat",
                 "discrete:x0_s1half_flat_sep": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1fourfifths_flat_sep": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1half_sep": "discrete:x0_s1half",
                 "discrete:x0_s1twothirds_sep": "discrete:x0_s1half_sep",
                 "discrete:x0_s1half_sep_lr1e3": "discrete:x0_s1half_sep",
                 "discrete:x0_s1third_sep_lr1e3": "discrete:x0_s1half_sep_lr1e3",
                 "discrete:x0_s1half_sep_lr1e3_trail2": "discrete:x0_s1half_sep_lr1e3",
                 "discrete:x0_s1half_sep_lr1e3_trail2_cb1024": "discrete:x0_s1half_sep_lr1e3_trail2",
                 "discrete:x0_s1half_sep_lr1e3_trail2_nl1": "discrete:x0_s1half_sep_lr1e3_trail2",
                 "discrete:x0_s1half_sep_lr1e3_trail2_ftdec": "discrete:x0_s1half_sep_lr1e3_trail2",
                 "discrete:x0_s1twothirds_flat_sep_enclr": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_enclr1e4": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_s1cos": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_ema": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_trail2": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_lr1e3": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_lr1e3_enc3e4": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_cb128": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_cb64": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_nl1": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_nl2": "discrete:x0_s1twothirds_flat_sep",
                 "discrete:x0_s1twothirds_flat_sep_nl1_cb64": "discrete:x0_s1twothirds_flat_sep_nl1",
                 "discrete:x0_s1twothirds_flat_sep_nl1_ftdec": "discrete:x0_s1twothirds_flat_sep_nl1",
                 "discrete:x0_s1twothirds_flat_sep_nl1_cb32": "discrete:x0_s1twothirds_flat_sep_nl1_cb64",
                 "discrete:x0_s1all_flat_joint500": "discrete:x0_s1twothirds_flat",
                 "discrete:x0_s1all_flat_sep_nl1_joint1000": "discrete:x0_s1twothirds_flat_sep_nl1"}
TARGET_MARGIN = 10  # the issue's target: ours at least this many points above the best peer on every tier
PROTOCOL_SEEDS = 3  # the issue's protocol: at least this many training seeds for a headline row


def _pair_label(key: tuple) -> str:
    """A (tier, set, budget) pair as the report's prose names it: "Tier S `mt10` at 4000 steps"."""
    return f"Tier {key[0]} `{key[1]}` at {key[2]} steps"


def _seeds_phrase(n: int) -> str:
    """"1 seed", "2 seeds": how the report counts training seeds in prose."""
    return f"{n} seed{'' if n == 1 else 's'}"


# Table 5's factors: (name, lerobot-train flag, the paper's values)
ABLATION_FACTORS = [
    ("chunk size", "chunk_size", (16, 32)),
    ("codebook size", "codebook_size", (256, 512, 1024)),
    ("latent dim", "latent_dim", (32, 64, 128)),
    ("latent tokens", "n_latent", (1, 8, 16)),
]
# The paper's Table 5 (MT-5, single Franka, real robot), success per task in %, for the "paper" column.
PAPER_TABLE5 = {
    ("chunk size", 16): (70, 85, 100, 60, 50), ("chunk size", 32): (85, 85, 100, 75, 60),
    ("codebook size", 256): (60, 80, 90, 65, 50), ("codebook size", 512): (60, 90, 90, 65, 55),
    ("codebook size", 1024): (80, 90, 100, 70, 60),
    ("latent dim", 32): (50, 75, 85, 50, 55), ("latent dim", 64): (60, 75, 95, 70, 65),
    ("latent dim", 128): (80, 90, 95, 70, 70),
    ("latent tokens", 1): (60, 85, 95, 65, 55), ("latent tokens", 8): (80, 90, 100, 75, 75),
    ("latent tokens", 16): (80, 90, 100, 70, 70),
}


def _short(task: str) -> str:
    return task.removesuffix("-v3")


def is_peer(policy: str) -> bool:
    """A LeRobot policy rather than one of our Discrete Policy variants (`discrete`, `discrete:<variant>`)."""
    return not policy.startswith("discrete")


def _load(path: Path | None) -> list[dict]:
    if path is None or not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def runs_at_once(runs: list[dict]) -> str:
    """How each seed's run shared the 2 cores, in the `seeds` column's order: `3x1` = 3 runs in parallel with 1
    torch thread each. Why: `train s` of a run that shared the CPU with two others is not a speed of its policy.
    The count is `runs_seen` (lerobot runs the harness saw live at once) where a row has it, else its `--jobs`."""
    cells = [f"{parallel_runs(r)}x{r['threads']}" for r in runs]
    return cells[0] if len(set(cells)) == 1 else ",".join(cells)


def train_s_cell(runs: list[dict]) -> str:
    """Mean `train s` of `runs`, one mean per host where their rows name more than one `machine`, e.g.
    `6985 (AMD EPYC (AVX2)) / 1720 (AMD EPYC (AVX-512))`. Why: hosts of this class differ up to ~4x on Tier V, so one
    mean over two hosts is the speed of neither. Rows older than the CPU in `machine` show "CPU not recorded"."""
    by_host: dict[str, list[float]] = defaultdict(list)
    for r in runs:
        by_host[r["machine"]].append(r["train_s"])
    if len(by_host) == 1:
        return f"{statistics.mean(next(iter(by_host.values()))):.0f}"
    # `provenance.machine()` writes "<arch> <CPU model> (<SIMD>), N cores, ...": the CPU is the first part past the arch
    cpu = {m: m.split(",")[0].partition(" ")[2] or "CPU not recorded" for m in by_host}
    return " / ".join(f"{statistics.mean(t):.0f} ({cpu[m]})" for m, t in by_host.items())


def parallel_runs(row: dict) -> int:
    """Runs that shared the CPU with this one (itself included): measured `runs_seen`, or the harness's `--jobs` in
    rows from before it was measured (those miss any other harness running beside them)."""
    return row.get("runs_seen") or row["jobs"]


def success_tables(rows: list[dict]) -> tuple[str, dict]:
    """Markdown per (tier, task set, training steps), rows = policies; and
    {(tier, tasks, steps): {policy: (mean, sd over seeds or None for one seed, n)}}. A set trained at two budgets
    is two tables: runs of different lengths are never averaged together or compared with each other."""
    by_set: dict[tuple, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        by_set[(r["tier"], r["tasks"], r["steps"])][r["policy"]].append(r)
    out, summary = [], {}
    for (tier, tasks, steps), policies in sorted(
            by_set.items(), key=lambda kv: (kv[0][0], len(next(iter(kv[1].values()))[0]["per_task_success"]), kv[0][2])):
        any_row = next(iter(policies.values()))[0]
        task_names = list(any_row["per_task_success"])
        out.append(f"### Tier {tier}: `{tasks}` ({len(task_names)} tasks, {steps} steps)\n")
        out.append(f"{steps} steps at batch {any_row['batch_size']}, {any_row['eval_episodes_per_task']} "
                   f"episodes per task (eval seed 1000), success in %.\n")
        header = ["policy", *map(_short, task_names), "mean", "spread (sd over seeds)", "seeds", "train s", "eval s",
                  "runs x threads", "note"]
        out.append("| " + " | ".join(header) + " |")
        out.append("|" + "---|" * len(header))
        key = (tier, tasks, steps)
        summary[key] = {}
        for policy, runs in sorted(policies.items(), key=lambda kv: -statistics.mean(r["mean_success"] for r in kv[1])):
            runs = sorted(runs, key=lambda r: r["seed"])  # parallel runs finish, and are recorded, in any order
            per_task = [statistics.mean(r["per_task_success"][t] for r in runs) for t in task_names]
            means = [r["mean_success"] for r in runs]
            sd = statistics.stdev(means) if len(means) > 1 else None
            spread = "n/a (1 seed)" if sd is None else f"{sd:.1f}"
            summary[key][policy] = (statistics.mean(means), sd, len(runs))
            notes = {**PEER_NOTES, **(TIER_V_NOTES if tier == "V" else {})}
            note = notes.get(policy, notes.get(policy.split(":")[0], ""))
            if runs[0].get("codes_in_use") is not None:
                note += (f"; seed {runs[0]['seed']}: codes in use {runs[0]['codes_in_use']}/{runs[0]['codebook_size']}, perplexity "
                         f"{runs[0]['perplexity']}, stage-1 L1 {runs[0]['stage1_l1']}")
            cells = [f"`{policy}`", *(f"{v:.0f}" for v in per_task), f"**{statistics.mean(means):.1f}**", spread,
                     ",".join(str(r["seed"]) for r in runs), train_s_cell(runs),
                     f"{statistics.mean(r['eval_s'] for r in runs):.0f}", runs_at_once(runs), note]
            out.append("| " + " | ".join(cells) + " |")
        if any(is_peer(p) for p in summary[key]):
            out.append("")
            for ours in (p for p in summary[key] if not is_peer(p)):
                gap, _, best = _margin(summary[key], ours)
                target = "meets" if gap >= TARGET_MARGIN else "misses"
                n = summary[key][ours][2]
                seeds = ("" if n >= PROTOCOL_SEEDS else
                         f" on {_seeds_phrase(n)}, fewer than the protocol's {PROTOCOL_SEEDS}")
                out.append(f"`{ours}` minus the best peer (`{best}`): **{gap:+.1f} points** ({target} the "
                           f"+{TARGET_MARGIN}-point target{seeds}).")
            out.append("")
        out.append("Commands (one run each; `{seed}` and the dataset root as in the rows' JSON lines):\n")
        for policy, runs in sorted(policies.items()):
            out.append(f"- `{policy}`: `{runs[0]['train_cmd']}` then `{runs[0]['eval_cmd']}` "
                       f"({runs[0]['date']}, {runs[0]['machine']}, commit {runs[0]['commit']}, "
                       f"{parallel_runs(runs[0])} "
                       f"runs in parallel with {runs[0]['threads']} torch thread each"
                       + (f", load average {runs[0]['load_avg_15min']} over training's last 15 min"
                          if "load_avg_15min" in runs[0] else "") + ")")
        out.append("")
    return "\n".join(out), summary


def success_plot(rows: list[dict], path: Path, tier: str = "S") -> Path | None:
    """Bars of per-task success per policy on one tier's MT10 (its largest set where MT10 was not run), at the
    shortest training budget it was run at (the one every peer has)."""
    rows = [r for r in rows if r["tier"] == tier]
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    largest = "mt10" if any(r["tasks"] == "mt10" for r in rows) else max(
        {r["tasks"] for r in rows}, key=lambda t: len(next(r for r in rows if r["tasks"] == t)["per_task_success"]))
    steps = min(r["steps"] for r in rows if r["tasks"] == largest)
    sel = [r for r in rows if r["tasks"] == largest and r["steps"] == steps]
    policies = sorted({r["policy"] for r in sel})
    tasks = list(sel[0]["per_task_success"])
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(tasks)), 3.5))
    width = 0.8 / len(policies)
    for i, p in enumerate(policies):
        runs = [r for r in sel if r["policy"] == p]
        vals = [statistics.mean(r["per_task_success"][t] for r in runs) for t in tasks]
        ax.bar([j + i * width for j in range(len(tasks))], vals, width, label=p)
    ax.set_xticks([j + 0.4 - width / 2 for j in range(len(tasks))], [_short(t) for t in tasks], rotation=30, ha="right")
    ax.set_ylabel("success %")
    ax.set_ylim(0, 100)
    ax.set_title(f"Tier {tier}, {largest}, {steps} steps: success per task")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scaling_plot(rows: list[dict], summary: dict, path: Path) -> Path | None:
    """One row per chain of nested sets: success vs number of tasks at the chain's shared budget (left), and our
    margin over the best peer at that budget and at equal updates per task (right)."""
    chains, tasks_of = nested_chains(rows)
    if not chains:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(chains), 2, figsize=(10, 3.5 * len(chains)), squeeze=False)
    for (left, right), chain in zip(axes, chains):
        n_tasks = {t: len(tasks_of[t]) for t in chain}
        steps = chain_budget(rows, chain)
        fixed = []
        if steps is not None:
            at = {t: summary[("S", t, steps)] for t in chain}
            for p in sorted({p for t in chain for p in at[t]}):
                xs = [n_tasks[t] for t in chain if p in at[t]]
                left.plot(xs, [at[t][p][0] for t in chain if p in at[t]], marker="o", label=p)
            left.set_xlabel(f"number of tasks ({steps} training steps each)")
            left.legend(fontsize=7)
            fixed = [(n_tasks[t], m[0]) for t in chain if (m := _margin(at[t], HEADLINE["S"]))]
        left.set_ylabel("mean success %")
        left.set_title(f"sets nested in {chain[-1]}", fontsize=9)
        if fixed:
            right.plot(*zip(*fixed), marker="o", label=f"{steps} steps for every set")
        for ratio, points in equal_update_margins(summary, chain, tasks_of).items():
            right.plot([n for n, _, _, _ in points], [g for _, _, g, _ in points], marker="s", linestyle="--",
                       label=f"{ratio:.0f} steps per task")
        right.axhline(TARGET_MARGIN, color="grey", linewidth=0.8, linestyle=":")
        right.set_xlabel("number of tasks")
        right.set_ylabel(f"{HEADLINE['S']} minus best peer (points)")
        if right.get_legend_handles_labels()[0]:  # a chain with one policy's rows so far has no margin to plot
            right.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def speed_table(rows: list[dict]) -> str:
    if not rows:
        return "Not measured yet: run `python examples/benchmark_speed.py --out outputs/bench/speed.jsonl`.\n"
    by = {r["setup"]: r for r in rows}
    ours = by.get("discrete (paper size)")
    act = by.get("act (default)")
    ddpm = by.get("diffusion (default, DDPM-100)")
    header = ["setup", "params (M)", "actions per chunk", "chunks timed", "chunk p50 ms", "chunk p90 ms",
              "per executed action ms", "train samples/s", "peak RSS MB"]
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        train = (f"{r['train_stage1_samples_per_s']:.2f} (stage 1) / {r['train_stage2_samples_per_s']:.2f} (stage 2)"
                 if "train_stage1_samples_per_s" in r else f"{r['train_samples_per_s']:.2f}")
        out.append("| " + " | ".join([
            r["setup"], f"{r['params_M']:.1f}", str(r["n_action_steps"]), str(r["chunks_timed"]),
            f"{r['chunk_p50_ms']:.0f}", f"{r['chunk_p90_ms']:.0f}", f"{r['per_action_ms']:.1f}", train,
            f"{r['peak_rss_MB']:.0f}"]) + " |")
    lines = ["\n".join(out), ""]
    act_amp = by.get("act (default + use_amp)")
    lines += [line for r in rows if r["setup"] in ("discrete (paper size)", *INFERENCE_SETUPS)
              and (line := speed_ratio_line(r, ddpm, act, act_amp))]
    same_backbone = by.get("discrete (paper size + ResNet18)")
    for mine, what in [(ours, "EfficientNet-B3 vs its ResNet18"), (same_backbone, "the same ResNet18 for both")]:
        if mine and ddpm:
            ratio1 = mine["train_stage1_samples_per_s"] / ddpm["train_samples_per_s"]
            ratio2 = mine["train_stage2_samples_per_s"] / ddpm["train_samples_per_s"]
            met = "met" if min(ratio1, ratio2) >= 1 else "missed"
            lines.append(f"- Training samples/s of `{mine['setup']}` vs default Diffusion Policy ({what}, a backbone "
                         f"per camera): stage 1 {ratio1:.2f}x, stage 2 {ratio2:.2f}x (target at equal backbone: "
                         f"at least 1x{': ' + met if mine is same_backbone else ''}).")
    for r in rows:
        if "inference_breakdown_ms" in r:
            parts = ", ".join(f"{k} {v:.0f} ms" for k, v in r["inference_breakdown_ms"].items())
            lines.append(f"- {r['setup']}, one chunk: {parts}.")
    lines += speed_floors(ours, ddpm, act, [r for r in rows if r["setup"] in INFERENCE_SETUPS])
    runs: dict[str, list[dict]] = {}
    for r in rows:  # rows appended by separate runs of the script each name their own run
        runs.setdefault(r["command"], []).append(r)
    for command, group in runs.items():
        r0 = group[0]
        which = "" if len(runs) == 1 else " (" + ", ".join(f"`{r['setup']}`" for r in group) + ")"
        lines.append(f"\nMeasured{which} {r0['date']} on {r0['machine']}, {r0['torch_threads']} torch threads, "
                     f"training batch {r0['train_batch_size']}: `{command}`.")
    return "\n".join(lines) + "\n"


# benchmark_speed.py's paper-size rows besides the default: other inference settings, and the from-scratch backbone
INFERENCE_SETUPS = ("discrete (paper size + DDIM-5)", "discrete (paper size + int8_inference)",
                    "discrete (paper size + DDIM-5 + int8_inference)",
                    "discrete (paper size + DDIM-5 + int8_inference, whole chunk executed)",
                    "discrete (paper size + use_amp)", "discrete (paper size + DDIM-5 + use_amp)",
                    "discrete (paper size, from-scratch backbone)",
                    "discrete (paper size, from-scratch backbone + DDIM-5 + int8_inference)")


def speed_ratio_line(row: dict, ddpm: dict | None, act: dict | None, act_amp: dict | None) -> str | None:
    """The speed targets for one Discrete Policy row, per executed action: against the default Diffusion Policy
    (100x faster) and ACT (within 3x); a `use_amp` row also against ACT under the same `use_amp`, since mixed
    precision speeds ACT up too. None when no peer row was measured."""
    ratios = []
    if ddpm:
        ratio = ddpm["per_action_ms"] / row["per_action_ms"]
        ratios.append(f"**{ratio:.1f}x** faster than LeRobot's default Diffusion Policy (target 100x: "
                      f"{'met' if ratio >= 100 else 'missed'})")
    for peer, what in [(act, "ACT"), (act_amp if row.get("use_amp") else None, "ACT with `use_amp`")]:
        if peer:
            ratio = row["per_action_ms"] / peer["per_action_ms"]
            ratios.append(f"**{ratio:.1f}x** {what}'s time (target within 3x: {'met' if ratio <= 3 else 'missed'})")
    return f"- `{row['setup']}`, per executed action: " + "; ".join(ratios) + "." if ratios else None


def ab_table(rows: list[dict]) -> str:
    """Setups timed in one process, one chunk of each in turn (benchmark_speed.py --ab): each against the first."""
    if not rows:
        return ""
    out = ["### Inference settings timed side by side (one process, alternating chunks)", "",
           "| setups (first = reference) | chunks each | chunk p50 ms | against the first | per executed action ms | "
           "per executed action, against the first |", "|---|---|---|---|---|---|"]
    for r in rows:
        first = r["chunk_p50_ms"][r["ab"][0]]
        steps = r.get("n_action_steps")  # rows before it was recorded have no per-action columns
        for name in r["ab"]:
            ms = r["chunk_p50_ms"][name]
            per_action = speed_up = ""
            if steps and name != r["ab"][0]:
                ratio = (ms / steps[name]) / (first / steps[r["ab"][0]])
                speed_up = f"{ratio:.1f}x slower" if ratio >= 1 else f"{1 / ratio:.1f}x faster"
            if steps:
                per_action = f"{ms / steps[name]:.1f}"
            out.append(f"| {name} | {r['chunks_timed']} | {ms:.0f} | {100 * (ms - first) / first:+.0f} % | "
                       f"{per_action} | {speed_up} |")
    out.append("\nRows of separate processes (the speed table) drift by more than these differences within minutes; "
               "here the setups alternate on the same observations. Per executed action: the chunk's p50 over the "
               "actions executed from it (`n_action_steps`; the queue's pops, under 1 ms each, not counted). "
               + "; ".join(
                   f"{r['date']}, {r['machine']}, {r['torch_threads']} torch threads, commit {r['commit']}: "
                   f"`{r['command']}`" for r in rows) + ".\n")
    return "\n".join(out)


def demos_clause(demos: Demos) -> str:
    """What a table's title adds for runs on other demonstrations; nothing for the protocol's plain ones."""
    return f", {demos_label(demos)}" if demos != PLAIN else ""


def inference_settings_table(rows: list[dict]) -> str:
    """Success of the same checkpoints under other inference settings (examples/benchmark_inference.py), each seed
    paired with its own recorded evaluation (same weights, same env seeds)."""
    if not rows:
        return ("Not measured yet: `python examples/benchmark_inference.py --results <harness out>/results.jsonl "
                "--policy NAME --tasks SET --steps N --setting 'NAME=FLAGS' --out examples/results/"
                "inference_settings.jsonl`.\n")
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["tier"], r["tasks"], r["steps"], row_demos(r), r["policy"], r["setting"],
                           r["flags"]), []).append(r)
    out = ["| checkpoints | setting | lerobot-eval flags | seeds | success per seed (recorded) | mean | recorded mean "
           "| difference | 2 SE |", "|---|---|---|---|---|---|---|---|---|"]
    for (tier, tasks, steps, run_demos, policy, setting, flags), group in groups.items():
        group = sorted(group, key=lambda r: r["seed"])
        diffs = [r["mean_success"] - r["recorded_mean_success"] for r in group]
        mean = statistics.mean(r["mean_success"] for r in group)
        recorded = statistics.mean(r["recorded_mean_success"] for r in group)
        se2 = f"{2 * statistics.stdev(diffs) / len(diffs) ** 0.5:.1f}" if len(diffs) > 1 else "n/a (1 seed)"
        per_seed = ", ".join(f"{r['mean_success']:.0f} ({r['recorded_mean_success']:.0f})" for r in group)
        demos = demos_clause(run_demos)
        out.append(f"| Tier {tier} `{tasks}`{demos}, `{policy}`, {steps} steps | {setting} | `{flags or '(none)'}` | "
                   f"{','.join(str(r['seed']) for r in group)} | {per_seed} | **{mean:.1f}** | {recorded:.1f} | "
                   f"{mean - recorded:+.1f} | {se2} |")
    out.append("\nDifference: the setting's mean minus the recorded rows' mean over the same seeds; 2 SE from the "
               "spread of the per-seed differences. An empty setting re-runs the recorded command, so its difference "
               "is run-to-run noise of the evaluation itself. A `--seed=S` setting runs other episodes (env seeds from "
               "S instead of 1000: other object and goal positions), on which no variant was picked: its difference "
               "is that of the episodes, and ours against a peer there is a margin free of that selection. "
               "Commands: `examples/benchmark_inference.py` (its "
               "docstring), one `lerobot-eval` per seed and setting, e.g. `" + rows[0]["eval_cmd"] + "` ("
               + rows[0]["date"] + ", commit " + rows[0]["commit"] + ").\n")
    return "\n".join(out)


def horizon_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Success against how many actions of each chunk run before the next prediction, for every (tier, set,
    budget, demonstrations) whose checkpoints of ours and of a peer were both evaluated at other `n_action_steps`
    (examples/benchmark_inference.py): the recorded rows give the trained value, the settings the others. Ours is
    `HEADLINE[tier]`, or, for an inference-only headline variant (`INFERENCE_ONLY_OF`, like `_trail2`), the policy it
    shares its training with where only that one was measured, or else the same for the tier's `EARLIER_HEADLINES`,
    in order; the table names the policy it shows."""
    def run_of(r: dict) -> tuple:
        return r["tier"], r["tasks"], r["steps"], row_demos(r)

    def ours_candidates(tier: str) -> tuple[str, ...]:
        headlines = (HEADLINE[tier], *EARLIER_HEADLINES.get(tier, ()))
        return tuple(p for h in headlines for p in (h, INFERENCE_ONLY_OF.get(h)) if p)

    by_set: dict[tuple, dict[tuple, dict[str, list[float]]]] = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    horizon_seeds: dict[tuple, dict[str, set[int]]] = defaultdict(lambda: defaultdict(set))  # of the rows shown
    for r in rows:
        horizon = _policy_flag(r["flags"], "n_action_steps")
        if horizon is None or not (r["policy"] in ours_candidates(r["tier"]) or is_peer(r["policy"])):
            continue
        coeff = re.findall(r"--policy\.temporal_ensemble_coeff=(\S+)", r["flags"])
        ensembled = coeff[-1] if coeff else None  # ACT's temporal ensembling, by its coefficient
        other = re.sub(r"--policy\.(n_action_steps|temporal_ensemble_coeff)=\S+", "", r["flags"]).strip()
        if other:  # another setting changed too (e.g. DDIM steps): not a horizon alone
            continue
        by_set[run_of(r)][(horizon, ensembled)][r["policy"]].append(r["mean_success"])
        horizon_seeds[run_of(r)][r["policy"]].add(r["seed"])
    for key, settings in by_set.items():
        for p, s in horizon_seeds[key].items():  # the trained value over the seeds the horizons ran on
            recorded = [r for r in success_rows if run_of(r) == key and r["policy"] == p and r["seed"] in s]
            if recorded:
                settings[(_policy_flag(recorded[0]["train_cmd"], "n_action_steps"), None)][p] = [
                    r["mean_success"] for r in recorded]
    out = []
    for (tier, tasks, steps, run_demos), settings in sorted(by_set.items()):
        measured = {p for v in settings.values() for p in v}
        ours = next((p for p in ours_candidates(tier) if p in measured), None)
        peer_names = sorted(p for p in measured if is_peer(p))
        if ours is None or not peer_names:
            continue
        policies = [ours, *peer_names]
        demos = demos_clause(run_demos)
        out += [f"Tier {tier} `{tasks}`, {steps} steps{demos}; mean over seeds, the trained value is the run's own "
                "success row:", "", "| actions run per prediction | " + " | ".join(f"`{p}`" for p in policies)
                + f" | `{policies[0]}` minus best peer |", "|---" * (len(policies) + 2) + "|"]
        for (horizon, ensembled) in sorted(settings, key=lambda k: (k[0], k[1] is None, k[1] or "")):
            cells = {p: settings[(horizon, ensembled)].get(p) for p in policies}
            means = {p: statistics.mean(v) for p, v in cells.items() if v}
            peers = [m for p, m in means.items() if p != policies[0]]
            diff = f"{means[policies[0]] - max(peers):+.1f}" if policies[0] in means and peers else ""
            label = f"{horizon} + ACT's temporal ensembling (coeff {ensembled})" if ensembled else str(horizon)
            out.append(f"| {label} | " + " | ".join(
                f"{means[p]:.1f} ({_seeds_phrase(len(cells[p]))})" if p in means else "" for p in policies) + f" | {diff} |")
        peer_runs = defaultdict(list)  # every peer's success rows on the set, at the trained horizon
        for r in success_rows:
            if run_of(r) == (tier, tasks, steps, run_demos) and is_peer(r["policy"]):
                peer_runs[r["policy"]].append(r["mean_success"])
        best = max(peer_runs, key=lambda p: statistics.mean(peer_runs[p]), default=None)
        if best is not None and best not in peer_names:
            out += ["", f"The best peer of this set's success table, `{best}` ({statistics.mean(peer_runs[best]):.1f}, "
                    f"{_seeds_phrase(len(peer_runs[best]))}), ran at no other horizon: the last column is against "
                    "the peers shown only."]
        out.append("")
    return "\n".join(out) + "\n" if out else "Not measured yet.\n"


def ddim_floor_line(row: dict) -> str | None:
    """What memory bandwidth allows DDIM at batch 1, from a measured row (None for rows of older runs, and for
    `use_amp` rows, whose GEMMs read weights cast to bf16 each chunk)."""
    if row.get("use_amp") or not {"memory_read_GBps", "denoiser_params_M", "denoiser_once_per_chunk_params_M",
                                  "inference_breakdown_ms"} <= row.keys():
        return None
    once, steps = row["denoiser_once_per_chunk_params_M"], row["ddim_steps"]
    int8 = row.get("denoiser_int8_params_M", 0.0)
    per_step = row["denoiser_params_M"] - once
    gb = ((per_step - int8) * 4 + int8) * steps * 1e6 / 1e9 + once * 4e6 / 1e9
    floor_ms = 1000 * gb / row["memory_read_GBps"]
    weights = (f"{per_step:.1f} M weights ({int8:.1f} M of them int8, the rest float32)" if int8
               else f"{per_step:.1f} M float32 weights")
    return (f"- `{row['setup']}`: DDIM at batch 1 reads the denoiser's weights from memory: {weights} at each of "
            f"{steps} steps plus {once:.1f} M once per chunk (the FiLM terms) = {gb:.2f} GB per chunk, which at "
            f"this machine's memory read bandwidth ({row['memory_read_GBps']:.1f} GB/s, a `sum` over 1 GiB) takes "
            f"at least {floor_ms:.0f} ms; measured {row['inference_breakdown_ms']['DDIM denoising']:.0f} ms.")


def speed_floors(ours: dict | None, ddpm: dict | None, act: dict | None, others: list[dict] = ()) -> list[str]:
    """What bounds paper-size inference on this machine, from the measured rows (`ours`, then `others` under other
    inference settings): the bullets for BENCHMARKS.md."""
    if not ours or "inference_breakdown_ms" not in ours:
        return []
    parts, n = ours["inference_breakdown_ms"], ours["n_action_steps"]
    lines = [line for r in [ours, *others] if (line := ddim_floor_line(r))]
    rest = sum(v for k, v in parts.items() if k != "DDIM denoising")
    budgets = []
    if ddpm:
        budgets.append(f"100x the default Diffusion Policy needs at most {ddpm['per_action_ms'] / 100 * n:.0f} ms")
    if act:
        budgets.append(f"3x ACT at most {3 * act['per_action_ms'] * n:.0f} ms")
    if budgets:
        lines.append(f"- Per chunk of {n} executed actions, " + " and ".join(budgets) + "; everything but DDIM "
                     f"(observation encoder, VQ-VAE decoder, text, snapping) takes {rest:.0f} ms of the paper-size "
                     "chunk.")
    return lines


def _same_session(date_a: str, date_b: str, hours: float = 1.0) -> bool:
    """Two speed rows ("YYYY-MM-DD HH:MM UTC") measured within `hours` of each other, i.e. on one machine session."""
    a, b = (datetime.strptime(d.removesuffix(" UTC"), "%Y-%m-%d %H:%M") for d in (date_a, date_b))
    return abs((a - b).total_seconds()) <= hours * 3600


def before_after_table(before: list[dict], after: list[dict]) -> str:
    """Each setup of the speed table beside its measurements at older commits (`--speed_before`), oldest first."""
    now = {r["setup"]: r for r in after if "inference_breakdown_ms" in r}  # Discrete Policy's own rows
    chains = {}
    for b in sorted(before, key=lambda r: r["date"]):
        if b["setup"] in now and "inference_breakdown_ms" in b:
            chains.setdefault(b["setup"], []).append(b)
    chains = {setup: [*rows, now[setup]] for setup, rows in chains.items()}
    if not chains:
        return ""
    first = next(iter(chains.values()))[0]
    parts = sorted({k for rows in chains.values() for r in rows for k in r.get("inference_breakdown_ms", {})
                    if all(k in x.get("inference_breakdown_ms", {}) for x in rows)},
                   key=list(first.get("inference_breakdown_ms", {})).index)
    header = ["setup", "commit", "measured", "chunk p50 ms", "per executed action ms", *(f"{k} ms" for k in parts)]
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for rows in chains.values():
        for r in rows:
            out.append("| " + " | ".join([r["setup"], f"`{r.get('commit', '?')}`", r["date"], f"{r['chunk_p50_ms']:.0f}",
                                          f"{r['per_action_ms']:.1f}",
                                          *(f"{r['inference_breakdown_ms'][k]:.0f}" for k in parts)]) + " |")
    out.append("")
    for setup, rows in chains.items():
        for b, a in zip(rows, rows[1:]):
            if not _same_session(b["date"], a["date"]):
                continue  # another session of the machine class: its speed differs by more than the change
            # every part of the chunk, so a change in one is read beside the run-to-run drift of the others
            changes = [f"{k} {x:.0f} -> {y:.0f} ms ({100 * (y - x) / x:+.0f} %)" for k in parts
                       if max(x := b["inference_breakdown_ms"][k], y := a["inference_breakdown_ms"][k]) >= 5]
            out.append(f"- {setup}, `{b.get('commit', '?')}` -> `{a.get('commit', '?')}` ({b['date']} -> "
                       f"{a['date']}): " + ", ".join([*changes, f"chunk {b['chunk_p50_ms']:.0f} -> "
                                                     f"{a['chunk_p50_ms']:.0f} ms"]) + ".")
    commands = {}
    for b in sorted(before, key=lambda r: r["date"]):
        commands.setdefault(b["command"], b["date"])
    cmds = "; ".join(f"{date}: `{command}`" for command, date in commands.items())
    return ("\n".join(out) + f"\n\nChanges are given between consecutive rows measured within an hour of each other "
            f"(one machine session). Before: {cmds}; after: the speed table's run.\n")


def profile_table(rows: list[dict]) -> str:
    """Top operators by share of self CPU time (benchmark_speed.py --profile), one row per profiled call and commit."""
    rows = [r for r in rows if "profile_top_operators" in r]
    if not rows:
        return ""
    out = ["| setup | commit | profiled call | top operators (share of self CPU time, calls) |", "|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["setup"], r["date"])):
        for call, ops in r["profile_top_operators"].items():
            cells = ", ".join(f"`{o['op']}` {100 * o['share']:.0f} % ({o['calls']})" for o in ops[:4])
            out.append(f"| {r['setup']} | `{r.get('commit', '?')}` | {call} | {cells} |")
    runs = {}
    for r in rows:
        runs.setdefault((r.get("commit", "?"), r["command"]), r)
    footer = [f"Measured {r['date']} at `{commit}` (1-min load average {r.get('load_avg_1min', '?')}, "
              f"{r.get('torch_threads', '?')} torch threads): `{command}`." for (commit, command), r in runs.items()]
    return "\n".join(out) + "\n\n" + "\n".join(footer) + "\n"


def latent_table(path: Path | None) -> str:
    if path is None or not path.exists():
        return "Not measured yet.\n"
    data = json.loads(path.read_text())
    out = ["| embedding | silhouette by task | held-out k-NN task accuracy |", "|---|---|---|"]
    for name, m in data["metrics"].items():
        out.append(f"| {name} | {m['silhouette_by_task']:+.3f} | {100 * m['knn_task_accuracy']:.1f} % |")
    out.append(f"\n{data['frames']} frames; figure: `{path.resolve().with_suffix('.png').relative_to(REPO)}`; command: "
               f"`{data.get('command', 'see examples/benchmark_report.py docstring')}`.\n")
    return "\n".join(out)


def probe_table(rows: list[dict]) -> str:
    """One row per (checkpoint, denoiser, DDIM sampling) measurement of examples/stage2_probe.py. Rows from before
    the probe recorded its sampling ran with diffusers' default spacing (`leading`) and the checkpoint's step count."""
    if not rows:
        return "Not measured yet: `python examples/stage2_probe.py ... --out examples/results/stage2_probe.jsonl`.\n"
    out = ["| checkpoint | denoiser | UNet widths | DDIM spacing | DDIM steps | last loss | codes equal to the encoder's, "
           "held-out frames (1 in 10) | training frames | frames measured (held out, training) | action L1 (zeros), "
           "held out | z_h std (codes) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    own = "the checkpoint's"
    for r in rows:
        checkpoint = r.get("policy_path", "outputs/bench/tier_s/mt10/discrete/seed1/train/checkpoints/last/pretrained_model")
        checkpoint = checkpoint.removeprefix("outputs/bench/").removesuffix("/train/checkpoints/last/pretrained_model")
        if r.get("denoiser", "fresh") == "checkpoint":
            denoiser = f"the checkpoint's own `{r['prediction_type']}` (trained on all frames: both columns are a fit)"
        else:
            clip = f", x_0 clip {r['clip_x0']}" if r.get("clip_x0") else ""
            denoiser = f"fresh `{r['prediction_type']}`, {r['steps']} steps at batch {r.get('batch_size', 64)}{clip}"
        fit, loss = r.get("train_code_agreement"), r.get("last_loss")
        widths = ",".join(map(str, r["unet_down_dims"])) if "unet_down_dims" in r else own
        # Rows from before the probe spread its frames took the first 256 of each in dataset order (the first tasks).
        frames = (f"{r['held_out_frames']}, {r['training_frames']} {r['frame_selection']}" if "frame_selection" in r
                  else "the first 256 of each")
        out.append(f"| `{checkpoint}` | {denoiser} | {widths} | {r.get('ddim_timestep_spacing', 'leading')} "
                   f"| {r.get('inference_steps', own)} | {'n/a' if loss is None else f'{loss:.3f}'} "
                   f"| {100 * r['code_agreement']:.1f} % | {'n/a' if fit is None else f'{100 * fit:.1f} %'} | {frames} "
                   f"| {r['action_l1']:.3f} ({r['zero_action_l1']:.3f}) | {r['z_h_std']:.2f} ({r['code_std']:.2f}) |")
    out.append("\nEach run measures the checkpoint's own denoiser before training its fresh ones, drawing the DDIM noise "
               "of each measurement in turn from one seed, so two runs on one checkpoint repeat its rows with other "
               "noise (their spread is the sampling noise).\n")
    out.append("\n" + "; ".join(sorted({f"{r['date']}: `{r['command']}`" for r in rows})) + ".\n")
    return "\n".join(out)


# Why a measured checkpoint has no success row beside it, in the headings of the tables that list such checkpoints.
UNSCORED_WHY = "not evaluated, or trained again after the run folder's success row was recorded"


def _row_of_checkpoint(rows: list[dict], checkpoint: str, measured: str, written: str | None = None) -> dict | None:
    """The success row of the run whose folder held `checkpoint` when it was measured (`measured`: "%Y-%m-%d %H:%M
    UTC"): its run_layout.run_folder, or in the layout before the budget was part of it (a later budget reused the
    folder) the last such run finished by then. None when no row's run folder holds it, or when the checkpoint was
    `written` (its weights' mtime, same format, provenance.checkpoint_written; unknown for rows recorded before
    2026-12-24) after the row was recorded: the folder was trained again, and the row scored other weights."""
    def holds(folder: Path) -> bool:
        return checkpoint.startswith(f"{folder}/")

    scored = [r for r in rows if written is None or written <= r["date"]]
    own = [r for r in scored if holds(run_folder(tier_dir(r["tier"]), r["tasks"], r["policy"], r["steps"], r["seed"],
                                                 row_demos(r)))]
    own = own or sorted((r for r in scored if r["date"] <= measured
                         and holds(legacy_run_folder(tier_dir(r["tier"]), r["tasks"], r["policy"], r["seed"]))),
                        key=lambda r: r["date"])[-1:]
    return own[0] if own else None


def composition_table(path: Path, success_rows: list[dict]) -> str:
    if not path.exists():
        return "Not measured yet: `examples/skill_composition.sh`.\n"
    d = json.loads(path.read_text())
    row = _row_of_checkpoint(success_rows, d["checkpoint"], d["date"], d.get("checkpoint_written"))
    out = [f"Instruction \"{d['instruction']}\" (never seen in training), checkpoint `{d['checkpoint']}`, "
           "10 episodes per scene, eval seed 1000:\n", "| scene | success of the scene's own task | with its own "
           "instruction (same checkpoint, Tier S table) |", "|---|---|---|"]
    for task, v in d["success"].items():
        ref = f"{row['per_task_success'][task]:.0f} %" if row and task in row["per_task_success"] else "n/a"
        out.append(f"| {task} | {v:.0f} % | {ref} |")
    out.append(f"\n{d['date']}: `{d.get('command', 'examples/skill_composition.sh')}`; the env scores only the scene's own task, so \"did both\" cannot be observed.\n")
    return "\n".join(out)


def action_dims(row: dict) -> str:
    """The action dimensions of an error_per_task row, by the names its dataset gave them (indices where it gave
    none, as the datasets written before metaworld_demos named MetaWorld's x, y, z, gripper)."""
    names = row.get("action_names")
    n = len(next(iter(row["per_task"].values()))["recon_l1_per_dim"])
    return ", ".join(names) if names else ", ".join(map(str, range(n))) + ": unnamed in the dataset"


def _error_rows_by_run(rows: list[dict], success_rows: list[dict]) -> tuple[dict[tuple, list[tuple[dict, dict]]],
                                                                             list[dict]]:
    """error_per_task rows paired with their run's success row, grouped by (tier, task set, policy, budget,
    demonstrations); and the rows of checkpoints no success row holds (e.g. a stage-1-only run, or a seed trained again
    after its recorded row)."""
    groups: dict[tuple, list[tuple[dict, dict]]] = defaultdict(list)
    unscored = []
    for r in rows:
        run = _row_of_checkpoint(success_rows, r["checkpoint"], r["date"], r.get("checkpoint_written"))
        if run is not None:
            groups[(run["tier"], run["tasks"], run["policy"], run["steps"], row_demos(run))].append((r, run))
        else:
            unscored.append(r)
    return groups, unscored


def _error_group_heading(key: tuple, pairs: list[tuple[dict, dict]]) -> str:
    """The line above one run group's table: its tier, set, budget, demonstrations, policy and seeds."""
    tier, tasks, policy, steps, demos = key
    seeds = ",".join(str(run["seed"]) for _, run in sorted(pairs, key=lambda p: p[1]["seed"]))
    return f"Tier {tier} `{tasks}`, {steps} steps{demos_clause(demos)}, `{policy}`, seeds {seeds}:"


def error_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per task, the runs' success beside where their actions go wrong (examples/error_per_task.py), averaged over
    the measured seeds of each (task set, policy, budget, demonstrations)."""
    if not rows:
        return ("Not measured yet: `python examples/error_per_task.py --policy_path <run>/checkpoints/last/"
                "pretrained_model --tasks <set> --dataset_root <its dataset> --out examples/results/error_per_task.jsonl`.\n")
    groups, unscored = _error_rows_by_run(rows, success_rows)
    out = ["Each run's training frames (every n-th), L1 in normalized action units over the chunk's real steps: "
           "stage-1 L1 = the VQ-VAE reconstructing the demonstrated chunk from its own codes (per action dimension, "
           "named as the dataset names them), the floor of what the policy can do with the stage-1 decoder; "
           "policy L1 = DDIM-sampled latents snapped to codes and decoded as inference decodes them (an `_ftdec` "
           "checkpoint with the decoder's stage-2 copy, so its policy L1 can fall below its stage-1 L1); codes "
           "equal = how often the snapped codes are the encoder's codes of the demonstration; "
           "demo step change = how far the demonstrated action moves per step (mean |a_t+1 - a_t|, same units; "
           "abrupt experts give chunks whose switch times the codes must carry). "
           "Success: the same runs' rows in the success tables. Tasks in order of stage-1 L1, worst first.", ""]
    recon_all, success_all = [], []
    for key, pairs in sorted(groups.items()):
        out += [_error_group_heading(key, pairs), "",
                f"| task | success % | stage-1 L1 | stage-1 L1 per dim ({action_dims(pairs[0][0])}) | policy L1 | codes equal "
                "| demo step change per dim |", "|---|---|---|---|---|---|---|"]
        task_names = sorted(pairs[0][0]["per_task"], key=lambda t: -statistics.mean(
            r["per_task"][t]["recon_l1"] for r, _ in pairs))
        for task in task_names:
            def mean(key: str) -> float:
                return statistics.mean(r["per_task"][task][key] for r, _ in pairs)
            success = statistics.mean(run["per_task_success"][task] for _, run in pairs)
            dims = [statistics.mean(d) for d in zip(*(r["per_task"][task]["recon_l1_per_dim"] for r, _ in pairs))]
            changes = [r["per_task"][task].get("demo_step_change_per_dim") for r, _ in pairs]
            change = ("n/a (not recorded)" if None in changes
                      else ", ".join(f"{statistics.mean(d):.3f}" for d in zip(*changes)))
            recon_all.append(mean("recon_l1"))
            success_all.append(success)
            out.append(f"| {task} | {success:.0f} | {mean('recon_l1'):.3f} | {', '.join(f'{v:.2f}' for v in dims)} | "
                       f"{mean('policy_l1'):.3f} | {100 * mean('code_agreement'):.0f} % | {change} |")
        out.append("")
    unscored_by_set: dict[tuple, list[dict]] = defaultdict(list)
    for r in unscored:
        unscored_by_set[tuple(sorted(r["per_task"]))].append(r)
    for tasks, set_rows in unscored_by_set.items():
        out += [f"Checkpoints without a success row ({UNSCORED_WHY}), stage-1 L1 per task (per dimension):", "",
                "| checkpoint | steps (stage 1) | " + " | ".join(tasks) + " |", "|---|---|" + "---|" * len(tasks)]
        for r in set_rows:
            cells = [f"{r['per_task'][t]['recon_l1']:.3f} ({', '.join(f'{v:.2f}' for v in r['per_task'][t]['recon_l1_per_dim'])})"
                     for t in tasks]
            t = r.get("trained")
            trained = (f"; run of {t['steps']} steps, `--policy.vqvae_steps={t['vqvae_steps']}`, seed {t['seed']}, "
                       f"batch {t['batch_size']}" if t else "")
            out.append(f"| `{r['checkpoint']}` | {r.get('optim_step', '?')} ({r.get('vqvae_steps_done', '?')}{trained}) | "
                       + " | ".join(cells) + " |")
        out.append("")
    if len(recon_all) > 2:
        out.append(f"Over these {len(recon_all)} (set, task) cells, Spearman's rank correlation of stage-1 L1 with "
                   f"success: **{statistics.correlation(recon_all, success_all, method='ranked'):+.2f}**.\n")
    out.append("Commands: " + "; ".join(f"{r['date']}: `{r['command']}`" for r in rows) + ".\n")
    return "\n".join(out)


def decoder_reliance_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per task, how the VQ-VAE decoder splits a chunk between its codes and the observation (error_per_task's
    `recon_l1_other_frame` / `recon_l1_other_codes`), averaged over the measured seeds of each run group."""
    swapped = [r for r in rows if all(m.get("recon_l1_other_frame") is not None for m in r["per_task"].values())]
    groups, unscored = _error_rows_by_run(swapped, success_rows)
    # (heading, error_per_task rows, their runs' success rows or None where no success row scored these weights)
    sections: list[tuple[str, list[dict], list[dict] | None]] = [
        (_error_group_heading(key, pairs), [r for r, _ in pairs], [run for _, run in pairs])
        for key, pairs in sorted(groups.items())]
    sections += [(f"`{r['checkpoint']}`, no success row of these weights ({UNSCORED_WHY}):", [r], None)
                 for r in unscored]
    if not sections:
        return ("Not measured yet: `python examples/error_per_task.py` (its `recon_l1_other_frame` and "
                "`recon_l1_other_codes`, recorded since 2026-12-23).\n")
    out = ["Stage-1 L1 on each run's training frames, as in the tables above, decoding the chunk's own codes with its "
           "own observation, with the observation (cameras, state, instruction) of another frame of the same task "
           "(another demonstration), and that frame's codes with the chunk's own observation. Where swapping the "
           "observation costs little and swapping the codes a lot, the codes carry the chunk by themselves: stage 1 "
           "trains the observation encoder only through the decoder, so it gets little to learn there, and stage 2 "
           "must read the codes off those features.", ""]
    for heading, measured, runs in sections:
        out += [heading, "",
                "| task | success % | stage-1 L1 | another frame's observation | another frame's codes "
                "| observation swap / own | codes swap / own |", "|---|---|---|---|---|---|---|"]
        ratios = []
        for task in measured[0]["per_task"]:
            def mean(key: str) -> float:
                return statistics.mean(r["per_task"][task][key] for r in measured)
            own, obs, codes = mean("recon_l1"), mean("recon_l1_other_frame"), mean("recon_l1_other_codes")
            ratios.append((obs / own, codes / own))
            success = ("n/a" if runs is None
                       else f"{statistics.mean(run['per_task_success'][task] for run in runs):.0f}")
            out.append(f"| {task} | {success} | {own:.3f} | {obs:.3f} | {codes:.3f} | {obs / own:.1f}x "
                       f"| {codes / own:.1f}x |")
        out += ["", f"Mean over its tasks: the observation swap multiplies the L1 by "
                f"**{statistics.mean(o for o, _ in ratios):.1f}x**, the codes swap by "
                f"**{statistics.mean(c for _, c in ratios):.1f}x**.", ""]
    return "\n".join(out)


def _success_row_episodes(r: dict, run: dict | None) -> bool:
    """Whether a closed-loop diagnostic row `r` ran the episodes of its checkpoint's success row `run`
    (lerobot-eval's env seeds and episode count) under the setting that row was scored with (no
    `--policy_setting`)."""
    eval_seed = re.search(r"--seed=(\d+)", run["eval_cmd"]) if run else None
    return (bool(eval_seed) and r["seed"] == int(eval_seed.group(1))
            and r["n_episodes"] == run["eval_episodes_per_task"] and not r.get("policy_settings"))


def _settings_key(r: dict) -> tuple:
    """A diagnostic row's inference setting (`--policy_setting`), hashable; () for the trained one."""
    return tuple(sorted((k, json.dumps(v)) for k, v in (r.get("policy_settings") or {}).items()))


def _diagnostic_not_measured(script: str) -> str:
    """What a closed-loop diagnostic table (examples/<script>.py) says before any row exists: the command to run."""
    return (f"Not measured yet: `python examples/{script}.py --policy_path <run>/checkpoints/last/pretrained_model "
            f"--out examples/results/{script}.jsonl`.\n")


def _diagnostic_runs(rows: list[dict], success_rows: list[dict]) -> list[tuple[dict, dict | None]]:
    """Each closed-loop diagnostic row with its checkpoint's success row (None if none matches): the success tables'
    episodes first, then by env seed, ours before the peers. Of rows that re-ran one checkpoint on the same episodes
    only the last is shown (a re-run that records more per episode supersedes the older row)."""
    latest = {(r["policy_path"], r.get("checkpoint_written"), r["seed"], r["n_episodes"], _settings_key(r)): r
              for r in rows}
    measured = [(r, _row_of_checkpoint(success_rows, r["policy_path"], r["date"], r.get("checkpoint_written")))
                for r in latest.values()]
    return sorted(measured, key=lambda m: (not _success_row_episodes(*m), m[0]["seed"],
                                           m[1] is not None and is_peer(m[1]["policy"]), m[0]["policy_path"]))


def _mean_offset(episodes: list[dict], key: str, reference: list[float] | None = None, sign: int = 1) -> str | None:
    """The episodes' mean of their vector `key` (e.g. x, y in cm), minus `reference`, times `sign`, one signed cell
    entry per component; None where no episode has a value."""
    values = [e[key] for e in episodes if e.get(key) is not None]
    if not values:
        return None
    ref = reference or [0.0] * len(values[0])
    return ", ".join(f"{sign * (statistics.mean(v[i] for v in values) - ref[i]):+.1f}" for i in range(len(ref)))


def _checkpoint_cells(r: dict, run: dict | None) -> list[str]:
    """A closed-loop diagnostic row's first cells: its checkpoint (named by its success row when one was found),
    that run's training seed, and the env seeds it ran."""
    name = (f"Tier {run['tier']} `{run['tasks']}` {run['steps']} steps `{run['policy']}`"
            + demos_clause(row_demos(run)) if run else f"`{r['policy_path']}`")
    if r.get("policy_settings"):
        name += ", run with `" + " ".join(f"--policy.{k}={v}" for k, v in r["policy_settings"].items()) + "`"
    return [name, str(run["seed"]) if run else "", f"{r['seed']}-{r['seed'] + r['n_episodes'] - 1}"]


def assembly_failure_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per checkpoint and set of env seeds, how its assembly-v3 episodes end (examples/assembly_failures.py): the
    first stage of MetaWorld's success test each episode never reached, how close to the peg's axis the lifted nut
    came, and how far each episode's peg was from the demonstrations' pegs."""
    if not rows:
        return _diagnostic_not_measured("assembly_failures")
    stages = ("success", "not_lifted", "not_aligned", "not_lowered")
    out = ["MetaWorld counts assembly-v3 solved when the round nut's centre is within 2 cm of the peg's axis and "
           "below its top. Each episode (LeRobot's eval rollout) is counted in the first stage it never reached. "
           "Env seeds 1000-1009 are the success tables' episodes (lerobot-eval: that checkpoint's assembly success "
           "in its success row, equal when the rollout is reproduced exactly); seeds 0-19 are the demonstrations' "
           "own initial states. Closest: the smallest xy distance of the lifted nut to the peg's axis, median over "
           "the episodes of each outcome. Offset: the nut's xy position minus the peg's at that step, mean over all "
           "episodes (a bias the checkpoint's placements share shows here; the nut starts at x = 0, y = 60 cm, the "
           "pegs lie at x from -10 to +10 cm and y from 75 to 84 cm, so -y is stopping short of the peg). Demo peg: "
           "the xy distance of the episode's peg to the nearest demonstration's peg, median per outcome. The offset "
           "splits into two shares, since MetaWorld's scripted expert carries the hand, not the nut, to a fixed "
           "point beside the peg: from the grasp, how far the nut sat from the demonstrations' grasp (the "
           "demonstrations' hand-minus-handle offset when the nut's handle first rose 2 cm, minus the episode's: a "
           "hand that closed 1 cm short moves the nut 1 cm on); from the hand, the hand's position minus the peg's "
           "at the closest step, minus the demonstrations' at their last, successful frame. Both are means over the "
           "lifted episodes (rows measured before these fields existed: n/a). They do not add up to the offset "
           "exactly: the nut can turn in the gripper (which moves its centre about the handle), and the closest step "
           "is not the demonstrations' last frame; neither remainder is measured apart. A row run with an inference "
           "setting (`--policy_setting`) names it; its lerobot-eval cell is n/a, as the success row was scored at "
           "the trained setting (that setting's own success is in the inference settings table).",
           "", "| run | seed | env seeds | " + " | ".join(stages) + " | closest cm, successes / failures "
           "| offset cm (x, y) | from the grasp cm (x, y) | from the hand cm (x, y) "
           "| demo peg cm, successes / failures | lerobot-eval % |",
           "|---" * (len(stages) + 9) + "|"]

    def median(values: list) -> str:
        return f"{statistics.median(values):.1f}" if values else "-"

    def mean_xy(r: dict, key: str, reference: list[float] | None = None, sign: int = 1) -> str:
        """`_mean_offset` over r's episodes; "-" where none has a value (none lifted), "n/a" where the row predates
        the field."""
        return _mean_offset(r["episodes"], key, reference, sign) or ("-" if key in r["episodes"][0] else "n/a")

    for r, run in _diagnostic_runs(rows, success_rows):
        outcome = {won: [e for e in r["episodes"] if (e["stage"] == "success") == won] for won in (True, False)}
        closest = " / ".join(median([e["min_radius_cm"] for e in outcome[w] if e["min_radius_cm"] is not None])
                             for w in (True, False))
        demo = " / ".join(median([e["demo_peg_distance_cm"] for e in outcome[w] if "demo_peg_distance_cm" in e])
                          for w in (True, False))
        has_demos = r.get("demo_grasp_offset_cm") is not None
        grasp = mean_xy(r, "grasp_offset_cm", r.get("demo_grasp_offset_cm"), -1) if has_demos else "n/a"
        hand = mean_xy(r, "hand_offset_xy_cm", r.get("demo_hand_offset_xy_cm")) if has_demos else "n/a"
        ref = run["per_task_success"].get("assembly-v3") if _success_row_episodes(r, run) else None
        cells = [*_checkpoint_cells(r, run), *(str(r["stages"].get(s, 0)) for s in stages), closest,
                 mean_xy(r, "offset_xy_cm"), grasp, hand, demo, f"{ref:.0f}" if ref is not None else "n/a"]
        out.append("| " + " | ".join(cells) + " |")
    out.append("\nCommands: " + "; ".join(f"{r['date']}: `{r['command']}`" for r in rows) + ".\n")
    return "\n".join(out)


def grasp_failure_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per checkpoint, task and set of env seeds, where its pick episodes lose the object
    (examples/grasp_failures.py): the first stage each episode never reached, and per outcome the gripper's
    smallest opening, how close the tool centre came, when and where the fingers closed, how the policy gripped,
    how the hand waited over the object and how high the object rose."""
    if not rows:
        return _diagnostic_not_measured("grasp_failures")
    stages = ("success", "not_reached", "not_lifted", "not_placed")
    out = ["Each episode (LeRobot's eval rollout) is counted in the first stage it never reached: `not_reached`, the "
           "tool centre never within 2 cm of the object (the scripted experts' grasp radius); `not_lifted`, reached "
           "but the object never rose 2 cm; `not_placed`, lifted but not to the goal. Opening: MetaWorld's "
           "observation 3, the fingers' separation (1 open). The scripted expert's fingers stop at about 0.48 on the "
           "pick-out-of-hole puck and close to about 0.3 on nothing (tests/test_grasp_failures.py), so a smallest "
           "opening near 0.3 is a grasp that closed beside the object. Closing: the tool centre's distance to the "
           "object when the fingers first closed past 0.6 (the experts: within about 1 cm; far more is a grasp "
           "closed before the hand got there). Closing step: that step (actions taken). Grip step: the first action "
           "that gripped (4th component above 0.05); grip effort: the median of that component from there to the "
           "closing step. The effort sets how fast the fingers close: the pick-out-of-hole expert grips at 0.1 "
           "from its 21st action, 15 cm above the puck, and its fingers pass 0.6 50-odd actions later with the "
           "tool centre at the puck; 30 actions at 0.1 on nothing leave them above 0.7 open, at 1.0 below 0.35. "
           "Reached step: the first step with the tool centre within 2 cm of the object; waiting dz: the tool "
           "centre's median height above the object (cm, negative below) from then to the closing step. The expert "
           "waits for its slow grip bobbing the hand over the puck (seed 1000: reached at 33, waiting dz -1.1, "
           "closing at 74; tests/test_grasp_failures.py holds it between -1.8 and -0.5); a policy that instead "
           "holds the hand about 2 cm below the puck's reference point closes its fingers, at the same effort, tens "
           "of actions later, when the hand has often risen without the puck. Opening, closest, closing, effort, "
           "reached, waiting dz and lift: medians over the episodes of each outcome (successes / failures; `-`: "
           "none; n/a: a row from before the field). Env seeds 1000-1009 are the success tables' episodes "
           "(lerobot-eval: that checkpoint's success on the task in its success row). The rollout runs the one "
           "task's envs alone, so a policy that samples (ours: DDIM from noise) draws other noise than in "
           "lerobot-eval's multi-task run and its successes can differ from that cell; a deterministic one (ACT) "
           "matches it.",
           "", "| run | seed | task | env seeds | " + " | ".join(stages) + " | smallest opening | closest cm "
           "| closing cm | closing step | grip step | grip effort | reached step | waiting dz cm | lift cm "
           "| lerobot-eval % |", "|---" * (len(stages) + 14) + "|"]

    def medians(r: dict, key: str, digits: int) -> str:
        if key not in r["episodes"][0]:
            return "n/a"
        cells = []
        for won in (True, False):
            values = [e[key] for e in r["episodes"] if e["success"] == won and e[key] is not None]
            cells.append(f"{statistics.median(values):.{digits}f}" if values else "-")
        return " / ".join(cells)

    for r, run in _diagnostic_runs(rows, success_rows):
        counts = Counter(e["stage"] for e in r["episodes"])
        ref = run["per_task_success"].get(r["task"]) if _success_row_episodes(r, run) else None
        name, seed, env_seeds = _checkpoint_cells(r, run)
        cells = [name, seed, f"`{r['task']}`", env_seeds, *(str(counts[s]) for s in stages),
                 medians(r, "min_opening", 2), medians(r, "closest_cm", 1), medians(r, "closing_cm", 1),
                 medians(r, "closing_step", 0), medians(r, "grip_step", 0), medians(r, "grip_effort", 2),
                 medians(r, "reached_step", 0), medians(r, "waiting_dz_cm", 1), medians(r, "lift_cm", 1),
                 f"{ref:.0f}" if ref is not None else "n/a"]
        out.append("| " + " | ".join(cells) + " |")
    out.append("\nCommands: " + "; ".join(f"{r['date']}: `{r['command']}`" for r in rows) + ".\n")
    return "\n".join(out)


REACH_RADIUS_CM = 5.0  # MetaWorld reach-v3's success test: the tool centre within 5 cm of the goal


def reach_failure_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per checkpoint and set of env seeds, how close its reach-v3 episodes came to the goal
    (examples/reach_failures.py): successes, the closest distance of the failures, and the tool centre's offset
    from the goal at that step."""
    if not rows:
        return _diagnostic_not_measured("reach_failures")
    above = [r["hand_above_tcp_cm"] for r in rows if r.get("hand_above_tcp_cm") is not None]
    expert = (f"MetaWorld's scripted expert steers the observed hand (`observation.state` 0:3, the hand body, "
              f"{statistics.mean(above):.1f} cm above the tool centre) onto the goal, so its tool centre converges to "
              f"about that far below the goal, just inside the test, and a hand at the goal's height leaves "
              f"{math.sqrt(max(REACH_RADIUS_CM ** 2 - statistics.mean(above) ** 2, 0)):.1f} cm of tolerance in the "
              "table plane. "
              if above else "")
    out = ["MetaWorld counts reach-v3 solved when the tool centre comes within 5 cm of the goal, and the "
           "demonstrations stop at their first such step, so none shows the tool centre closer than 5 cm. " + expert
           + "Each episode runs through LeRobot's eval rollout; env seeds 1000-1009 are the success tables' episodes "
           "(lerobot-eval: that checkpoint's reach success in its success row). Closest: the failures' smallest "
           "tool-centre distance to the goal, each. Offset: the tool centre minus the goal at each failure's "
           "closest step, mean over the failures (x, y, z; z > 0 is above the goal).",
           "", "| run | seed | env seeds | successes | failures' closest cm | failures' offset cm (x, y, z) "
           "| lerobot-eval % |", "|---" * 7 + "|"]
    for r, run in _diagnostic_runs(rows, success_rows):
        failed = [e for e in r["episodes"] if not e["success"]]
        closest = ", ".join(f"{e['closest_cm']:.1f}" for e in sorted(failed, key=lambda e: e["closest_cm"]))
        ref = run["per_task_success"].get("reach-v3") if _success_row_episodes(r, run) else None
        cells = [*_checkpoint_cells(r, run), f"{r['n_episodes'] - len(failed)} / {r['n_episodes']}", closest or "-",
                 _mean_offset(failed, "offset_cm") or "-", f"{ref:.0f}" if ref is not None else "n/a"]
        out.append("| " + " | ".join(cells) + " |")
    out.append("\nCommands: " + "; ".join(f"{r['date']}: `{r['command']}`" for r in rows) + ".\n")
    return "\n".join(out)


def demos_table(other_rows: list[dict], plain_rows: list[dict], flags: str, label: str) -> str:
    """Per (tier, set, budget, demonstrations), each policy trained on other demonstrations than the protocol's
    (`benchmark_success.py FLAGS`), named `label` in the table, against the same policy, seeds and budget on the
    plain demonstrations, and ours minus the best peer on each."""
    if not other_rows:
        return f"Not measured yet: `python examples/benchmark_success.py ... {flags}`.\n"
    groups: dict[tuple, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in other_rows:
        groups[(r["tier"], r["tasks"], r["steps"], row_demos(r))][r["policy"]].append(r)
    out = []
    for (tier, tasks, steps, demos), policies in sorted(groups.items()):
        task_names = list(next(iter(policies.values()))[0]["per_task_success"])
        out.append(f"Tier {tier} `{tasks}`, {steps} steps{demos_clause(demos)}; plain: the same policy, seeds and "
                   "budget on the plain demonstrations (the success table's rows). Success in %.\n")
        header = ["policy", "demos", *map(_short, task_names), "mean", "sd over seeds", "seeds", "train s",
                  "runs x threads"]
        out += ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        means: dict[str, dict[str, float]] = {label: {}, "plain": {}}
        for policy, runs in sorted(policies.items(), key=lambda kv: (is_peer(kv[0]), kv[0])):
            seeds = sorted(r["seed"] for r in runs)
            plain = [r for r in plain_rows if r["seed"] in seeds
                     and (r["tier"], r["tasks"], r["steps"], r["policy"]) == (tier, tasks, steps, policy)]
            for demos_name, rs in ((label, runs), ("plain", plain)):
                if sorted(r["seed"] for r in rs) != seeds:
                    out.append(f"| `{policy}` | {demos_name} | " + " | ".join(["n/a"] * (len(task_names) + 5)) + " |")
                    continue
                means[demos_name][policy] = statistics.mean(r["mean_success"] for r in rs)
                sd = f"{statistics.stdev(r['mean_success'] for r in rs):.1f}" if len(rs) > 1 else "n/a (1 seed)"
                per_task = (statistics.mean(r["per_task_success"][t] for r in rs) for t in task_names)
                out.append(f"| `{policy}` | {demos_name} | " + " | ".join(f"{v:.0f}" for v in per_task)
                           + f" | **{means[demos_name][policy]:.1f}** | {sd} | {','.join(map(str, seeds))} | "
                           f"{train_s_cell(rs)} | {runs_at_once(rs)} |")
        out.append("")
        for demos_name, m in means.items():
            ours = [p for p in m if not is_peer(p)]
            peers = [p for p in m if is_peer(p)]
            for o in ours:
                if peers:
                    best = max(peers, key=m.get)
                    n = len(policies[o])
                    out.append(f"- {demos_name} demos: `{o}` minus `{best}` **{m[o] - m[best]:+.1f}** points"
                               + (f" (on {_seeds_phrase(n)}, fewer than the protocol's {PROTOCOL_SEEDS})."
                                  if n < PROTOCOL_SEEDS else "."))
        out.append("\nCommands: " + "; ".join(sorted({f"`{r['train_cmd']}`" for rs in policies.values()
                                                       for r in rs[:1]})) + ".\n")
    return "\n".join(out)


def goal_marker_table(rows: list[dict], success_rows: list[dict]) -> str:
    """Per task, the pixels MetaWorld's goal marker covers in Tier V's cameras (examples/goal_pixels.py) beside the
    Tier V success of the best peer (by mean success over its seeds) and of `HEADLINE["V"]` (the headline's ours,
    at its largest budget run), on the Tier V runs whose set holds every measured task."""
    if not rows:
        return ("Not measured yet: `python examples/goal_pixels.py --tasks mt10 --image_sizes 48,96 "
                "--out examples/results/goal_pixels.jsonl`.\n")
    sizes = sorted({r["image_size"] for r in rows})
    pixels = {(r["task"], r["image_size"]): r["pixels"] for r in rows}
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    tier_v = [r for r in success_rows if r["tier"] == "V" and set(tasks) <= set(r["per_task_success"])]
    runs: dict[tuple, list[dict]] = defaultdict(list)
    for r in tier_v:
        runs[(r["policy"], r["steps"])].append(r)
    best = {}
    peer_means = {k: statistics.mean(r["mean_success"] for r in v) for k, v in runs.items() if is_peer(k[0])}
    if peer_means:
        best[True] = max(peer_means, key=peer_means.get)
    ours = [k for k in runs if k[0] == HEADLINE["V"]]
    if ours:
        best[False] = max(ours, key=lambda k: k[1])
    header = ["task", *(f"goal px at {n}x{n} (corner2 / corner3)" for n in sizes),
              *(f"Tier V success % `{best[p][0]}` ({best[p][1]} steps)" for p in (True, False) if p in best)]
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for task in tasks:
        cells = [task]
        for n in sizes:
            px = pixels.get((task, n))
            cells.append("no goal site" if px is None else " / ".join(f"{px[c]['mean']:.1f}" for c in px))
        for p in (True, False):
            if p in best:
                v = runs[best[p]]
                cells.append(f"{statistics.mean(r['per_task_success'][task] for r in v):.0f}")
        out.append("| " + " | ".join(cells) + " |")
    out.append("\nPixels that change when the `goal` site is hidden, mean over each row's resets (env seeds from "
               "1000). Commands: " + "; ".join(sorted({f"{r['date']}: `{r['cmd']}`" for r in rows})) + ".\n")
    return "\n".join(out)


def embodiment_table(rows: list[dict]) -> str:
    if not rows:
        return "Not measured yet: `EMBODIMENT=aloha|kitchen bash examples/embodiment_job.sh`.\n"
    out = []
    for (embodiment, tasks) in sorted({(r["embodiment"], r["tasks"]) for r in rows}):
        group = [r for r in rows if (r["embodiment"], r["tasks"]) == (embodiment, tasks)]
        names = list(group[0]["per_task_success"])
        out += [f"**{embodiment}** (`{tasks}`), {group[0]['episodes_per_task']} episodes per task, eval seed 1000:\n",
                "| policy | " + " | ".join(names) + " | mean | steps x batch | train s | eval s |",
                "|---" * (len(names) + 5) + "|",
                "| scripted expert (demo generation) | " + " | ".join(
                    f"{group[0]['expert_success'][t]:.0f} %" if group[0]["expert_success"].get(t) is not None
                    else "n/a" for t in names) + " | | | | |"]
        for r in sorted(group, key=lambda r: -r["mean_success"]):
            out.append(f"| `{r['policy']}` | " + " | ".join(f"{r['per_task_success'][t]:.0f} %" for t in names)
                       + f" | {r['mean_success']:.1f} % | {r['steps']} x {r['batch_size']} | "
                       f"{r['train_s'] or 0:.0f} | {r['eval_s'] or 0:.0f} |")
        staged = [r for r in group if r.get("max_rewards")] if embodiment in REWARD_STAGES else []
        if staged:
            out += ["", f"Highest reward stage each episode reached ({REWARD_STAGES[embodiment]}), episodes per stage:",
                    "", "| policy | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
            out += [f"| `{r['policy']}` | " + " | ".join(_stage_counts(r["max_rewards"][t]) for t in names) + " |"
                    for r in staged]
        out.append("\n" + "; ".join(sorted({f"{r['date']} at {r['commit']}: `{r['command']}`" for r in group})) + "\n")
    return "\n".join(out)


# Envs whose reward counts sub-goals reached, so a failed episode still shows how far the policy got.
REWARD_STAGES = {"aloha": "gym-aloha's 0-4: transfer_cube 1 right gripper touches the cube, 2 lifts it, 3 left "
                          "gripper touches it, 4 holds it in the air; insertion 1 both grippers touch peg and socket, "
                          "2 both lifted, 3 peg touches socket in the air, 4 peg touches the pin"}


def _stage_counts(max_rewards: list[float]) -> str:
    """`[2, 0, 2, 1]` -> `0:1 1:1 2:2` (episodes per highest stage reached)."""
    counts = defaultdict(int)
    for m in max_rewards:
        counts[int(m)] += 1
    return " ".join(f"{k}:{v}" for k, v in sorted(counts.items()))


def _policy_flag(cmd: str, key: str) -> int | None:
    """The integer value a run's lerobot-train command gave `--policy.<key>` (the last one wins, as in draccus)."""
    values = re.findall(rf"--policy\.{key}=(\d+)", cmd)
    return int(values[-1]) if values else None


def ablation_settings(rows: list[dict]) -> tuple[list[dict], dict, dict[tuple, list[dict]]]:
    """The ablation runs grouped by Table 5 setting: (base runs, {flag: base value}, {(factor, value): runs}).

    Every `discrete:ablation_*` run is `discrete:x0` with one factor changed; which one and to what is read from the
    run's own lerobot-train command. The base runs count under every factor at their own value."""
    ablations = [r for r in rows if r["policy"].startswith(ABLATION_PREFIX)]
    if not ablations:
        return [], {}, {}
    tier, tasks, steps = ablations[0]["tier"], ablations[0]["tasks"], ablations[0]["steps"]
    runs = [r for r in rows if r["tier"] == tier and r["tasks"] == tasks and r["steps"] == steps
            and (r["policy"] == ABLATION_BASE or r["policy"].startswith(ABLATION_PREFIX))]
    base = [r for r in runs if r["policy"] == ABLATION_BASE]
    if not base:
        return [], {}, {}
    base_value = {key: _policy_flag(base[0]["train_cmd"], key) for _, key, _ in ABLATION_FACTORS}
    by_setting: dict[tuple, list[dict]] = defaultdict(list)
    for r in runs:
        if r["policy"] == ABLATION_BASE:
            for name, key, _ in ABLATION_FACTORS:
                by_setting[(name, base_value[key])].append(r)
            continue
        changed = [(name, _policy_flag(r["train_cmd"], key)) for name, key, _ in ABLATION_FACTORS
                   if _policy_flag(r["train_cmd"], key) != base_value[key]]
        if len(changed) == 1:
            by_setting[changed[0]].append(r)
    return base, base_value, by_setting


def ablation_table(rows: list[dict]) -> str:
    """The paper's Table 5 on our data, one row per setting, next to the mean of the paper's own row."""
    base, base_value, by_setting = ablation_settings(rows)
    if not base:
        return "Not measured yet.\n"
    tasks, steps = base[0]["tasks"], base[0]["steps"]
    task_names = list(base[0]["per_task_success"])
    header = ["factor", "value", *map(_short, task_names), "mean", "sd over seeds", "seeds", "codes in use",
              "stage-1 L1", "train s", "paper (MT-5 mean)"]
    out = [f"Tier S `{tasks}`, {steps} steps at batch {base[0]['batch_size']}, "
           f"{base[0]['eval_episodes_per_task']} episodes per task (eval seed 1000), success in %. Every run is "
           f"`{ABLATION_BASE}` (the CPU flag set + `prediction_type=sample`: "
           + ", ".join(f"{name} {base_value[key]}" for name, key, _ in ABLATION_FACTORS)
           + ") with one factor changed; the `paper` column is the mean of the paper's Table 5 row (MT-5, real "
           "Franka, paper-size model), for the direction of each finding, not for the level.\n",
           "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    verdicts = []
    base_means = [r["mean_success"] for r in base]
    base_sd = statistics.stdev(base_means) if len(base_means) > 1 else None
    for name, key, values in ABLATION_FACTORS:
        measured = {}
        for value in sorted({v for (n, v) in by_setting if n == name} | set(values)):
            group = by_setting.get((name, value), [])
            paper = PAPER_TABLE5.get((name, value))
            paper_cell = f"{statistics.mean(paper):.0f}" if paper else ""
            if not group:
                out.append("| " + " | ".join([name, str(value), *("" for _ in task_names), "not run",
                                              *("" for _ in range(5)), paper_cell]) + " |")
                continue
            means = [g["mean_success"] for g in group]
            measured[value] = statistics.mean(means)
            codes = f"{group[0]['codes_in_use']}/{group[0]['codebook_size']}" if "codes_in_use" in group[0] else ""
            out.append("| " + " | ".join([
                name, f"{value}" + (" (base)" if value == base_value[key] else ""),
                *(f"{statistics.mean(g['per_task_success'][t] for g in group):.0f}" for t in task_names),
                f"**{measured[value]:.1f}**", f"{statistics.stdev(means):.1f}" if len(means) > 1 else "n/a",
                ",".join(str(g["seed"]) for g in group), codes, f"{group[0].get('stage1_l1') or ''}",
                train_s_cell(group), paper_cell]) + " |")
        if len(measured) > 1:
            paper_best = max((v for v in values if (name, v) in PAPER_TABLE5),
                             key=lambda v: statistics.mean(PAPER_TABLE5[(name, v)]))
            base_m, tol = measured[base_value[key]], 2 * base_sd if base_sd is not None else 0.0
            better = [v for v, m in sorted(measured.items()) if m - base_m > tol]
            worse = [v for v, m in sorted(measured.items()) if base_m - m > tol]
            reproduced = not better if paper_best == base_value[key] else paper_best in better
            verdicts.append(
                f"- {name}: the paper's best is {paper_best}; here "
                + ", ".join(f"{v}: {m:.1f}" for v, m in sorted(measured.items()))
                + f" -> **{'reproduced' if reproduced else 'not reproduced'}** (a difference counts beyond "
                f"{tol:.1f} points, 2 sd of the base's seeds)"
                + (f"; better than the base: {', '.join(map(str, better))}" if better else "")
                + (f"; worse than the base: {', '.join(map(str, worse))}" if worse else ""))
    out += ["", *verdicts, "", f"Commands: as `{ABLATION_BASE}` in the MT10 table, plus the run's own policy flags:", ""]
    ablated = {id(r): r for group in by_setting.values() for r in group if r["policy"] != ABLATION_BASE}
    base_flags = set(shlex.split(base[0]["train_cmd"]))
    for r in sorted(ablated.values(), key=lambda r: (r["policy"], r["seed"])):
        extra = [f for f in shlex.split(r["train_cmd"]) if f.startswith("--policy.") and f not in base_flags]
        out.append(f"- `{r['policy']}` seed {r['seed']}: `{shlex.join(extra)}` ({r['date']}, commit {r['commit']})")
    return "\n".join(out) + "\n"


def nested_chains(rows: list[dict]) -> tuple[list[list[str]], dict[str, set]]:
    """Chains of Tier S task sets nested in one another, each smallest set first, largest chain first; and each
    set's tasks.

    Each set that contains a measured subset and lies in no bigger such set tops one chain (MT10 over its 2- and
    5-task subsets; LeRobot's `hard` group over a subset of it); a set with no subset measured (`medium`) is a
    table of its own, not a point on any curve."""
    tasks_of = {r["tasks"]: set(r["per_task_success"]) for r in rows if r["tier"] == "S"}
    nesting = [t for t in tasks_of if any(tasks_of[u] < tasks_of[t] for u in tasks_of)]
    tops = [t for t in nesting if not any(tasks_of[t] < tasks_of[u] for u in nesting)]
    chains = [sorted((t for t in tasks_of if tasks_of[t] <= tasks_of[top]), key=lambda t: len(tasks_of[t]))
              for top in sorted(tops, key=lambda t: -len(tasks_of[t]))]
    return chains, tasks_of


def chain_budget(rows: list[dict], chain: list[str]) -> int | None:
    """The training steps every set of the nested chain was run at (the smallest, if several): the one budget the
    success-vs-tasks table compares sets at. None when there is no chain or no budget all its sets share."""
    budgets = [{r["steps"] for r in rows if r["tier"] == "S" and r["tasks"] == t} for t in chain]
    common = set.intersection(*budgets) if budgets else set()
    return min(common) if common else None


def _margin(pol: dict, ours: str) -> tuple[float, float | None, str] | None:
    """`ours`'s mean minus the best peer's on one (set, budget) (`pol`: policy -> (mean, sd, n)), the standard error
    of that difference (`_difference`), and the peer; None if either policy is missing."""
    peers = {p: v[0] for p, v in pol.items() if is_peer(p)}
    if ours not in pol or not peers:
        return None
    best = max(peers, key=peers.get)
    return *_difference(pol[ours], pol[best]), best


def _difference(a: tuple, b: tuple) -> tuple[float, float | None]:
    """Mean of `a` minus mean of `b` ((mean, sd over seeds, n) each) and its standard error from the two seed
    spreads; None when either has one seed."""
    (mean, sd, n), (other, other_sd, other_n) = a, b
    se = None if sd is None or other_sd is None else math.sqrt(sd**2 / n + other_sd**2 / other_n)
    return mean - other, se


def peers_not_run(summary: dict, key: tuple) -> list[str]:
    """The peers run somewhere on `key`'s tier but not on `key` (tier, set, budget), so that its "best peer" is only
    the best of those run: a peer run here in no setting by its name (`act`), one run here in some settings by the
    re-tuned settings missing (`act:lr3e4`; not its defaults: a re-tuned run stands in for those), leaving out a
    setting that another setting of the same peer beat on every set of the tier where both ran (`act:lr1e3` below
    `act:lr3e4`): running it would not raise the best peer.
    `summary`: (tier, set, steps) -> {policy: (mean, sd, n)}, as `success_tables` returns it."""
    base = lambda p: p.split(":")[0]
    tier = {k: means for k, means in summary.items() if k[0] == key[0]}
    on_tier = {p for means in tier.values() for p in means if is_peer(p)}

    def beaten(p: str) -> bool:
        for q in on_tier - {p}:
            shared = [means for means in tier.values() if p in means and q in means]
            if base(q) == base(p) and shared and all(m[q][0] > m[p][0] for m in shared):
                return True
        return False

    here = {p for p in summary[key] if is_peer(p)}
    bases_here = {base(p) for p in here}
    return sorted({base(p) for p in on_tier if base(p) not in bases_here}
                  | {p for p in on_tier - here if base(p) in bases_here and ":" in p and not beaten(p)})


def headline_table(summary: dict) -> tuple[str, str]:
    """Each tier's `HEADLINE` against the best peer on every (tier, set, budget) both were run on, judged against the
    issue's +10-point target; and a one-line verdict (for the README)."""
    margins = {k: m for k in sorted(summary, key=lambda k: (k[0], k[2], k[1]))
               if k[0] in HEADLINE and (m := _margin(summary[k], HEADLINE[k[0]]))}
    ours_md = ", ".join(f"Tier {tier} `{name}`" for tier, name in HEADLINE.items())
    if not margins:
        return f"No run of ours ({ours_md}) beside a peer yet.\n", ""
    out = ["| tier | set | steps | ours | ours (seeds) | best peer (seeds) | margin | two standard errors | "
           f"+{TARGET_MARGIN}-point target | peers not run here |", "|---|---|---|---|---|---|---|---|---|---|"]
    absent = {k: peers_not_run(summary, k) for k in margins}
    for k, (gap, se, best) in margins.items():
        (ours, _, n), (peer, _, n_peer) = summary[k][HEADLINE[k[0]]], summary[k][best]
        out.append(f"| {k[0]} | `{k[1]}` | {k[2]} | `{HEADLINE[k[0]]}` | {ours:.1f} ({n}) | `{best}` {peer:.1f} "
                   f"({n_peer}) | **{gap:+.1f}** | {'' if se is None else f'{2 * se:.1f}'} | "
                   f"{'met' if gap >= TARGET_MARGIN else 'missed'} | {', '.join(f'`{p}`' for p in absent[k])} |")
    missed = [f"{_pair_label(k)} ({gap:+.1f} against `{best}`)"
              for k, (gap, _, best) in margins.items() if gap < TARGET_MARGIN]
    partial = [_pair_label(k) for k, (gap, _, _) in margins.items()
               if gap >= TARGET_MARGIN and absent[k]]
    not_run = [_pair_label(k) for k, pol in sorted(summary.items())
               if k not in margins and any(is_peer(p) for p in pol)]
    verdict = (f"Ours ({ours_md}) meets the +{TARGET_MARGIN}-point target over the best peer on "
               f"{len(margins) - len(missed)} of {len(margins)} (tier, set, budget) pairs; missed on: "
               + (", ".join(missed) or "none") + "."
               + (f" Met only against the peers that were run there (not every peer was): {', '.join(partial)}."
                  if partial else "")
               + (f" Not run for ours beside a peer's run: {', '.join(not_run)}." if not_run else ""))
    return "\n".join([*out, "", verdict]) + "\n", verdict


def variant_table(summary: dict) -> str:
    """Each of our variants (`discrete:<name>`, not the ablations) against its base (`VARIANT_BASES`, else
    `discrete:x0`) on every (tier, set, budget) both were run on: the difference and whether it exceeds two standard
    errors of the seeds' spread."""
    variants = sorted({p for pol in summary.values() for p in pol
                       if not is_peer(p) and p != ABLATION_BASE and not p.startswith(ABLATION_PREFIX)})
    out = []
    ordered = sorted(summary, key=lambda k: (k[0], k[2], k[1]))
    for v in variants:
        base_name = VARIANT_BASES.get(v, ABLATION_BASE)
        keys = [k for k in ordered if v in summary[k] and base_name in summary[k]]
        if not keys:
            continue
        out += [f"`{v}` against `{base_name}` (`{v}`: {PEER_NOTES.get(v, 'see its rows')}):", "",
                f"| tier | set | steps | `{base_name}` (seeds) | `{v}` (seeds) | difference | two standard errors | "
                "verdict |", "|---|---|---|---|---|---|---|---|"]
        better = positive = 0
        for k in keys:
            (base, _, n_base), (mean, _, n) = summary[k][base_name], summary[k][v]
            diff, se = _difference(summary[k][v], summary[k][base_name])
            positive += diff > 0
            verdict = ("n/a (a 1-seed row)" if se is None else
                       {1: "better", -1: "worse", 0: "within the seeds' spread"}[_beyond_spread(diff, 2 * se)])
            better += verdict == "better"
            out.append(f"| {k[0]} | `{k[1]}` | {k[2]} | {base:.1f} ({n_base}) | {mean:.1f} ({n}) | {diff:+.1f} | "
                       f"{'' if se is None else f'{2 * se:.1f}'} | {verdict} |")
        # a positive difference inside the seeds' spread is not a win: count the verdicts, show the signs apart
        out += ["", f"Better (beyond two standard errors) on {better} of {len(keys)} (set, budget) pairs; "
                f"a positive difference on {positive}."]
        # a variant that meets the target where its base does not is a headline candidate: say what it still lacks
        peered = [k for k in keys if _margin(summary[k], v)]
        met = {name: sum(_margin(summary[k], name)[0] >= TARGET_MARGIN for k in peered) for name in (v, base_name)}
        if met[v] > met[base_name]:
            tiers = {k[0] for k in keys}
            missing = [_pair_label(k) for k in ordered
                       if k[0] in tiers and base_name in summary[k] and v not in summary[k]]
            # a pair on fewer seeds than the protocol asks is run but not yet headline-grade
            few = [f"{_pair_label(k)} ({_seeds_phrase(n)})" for k in keys
                   if (n := summary[k][v][2]) < PROTOCOL_SEEDS]
            out.append(f"Against the best peer on the {len(peered)} of these pairs a peer ran on: `{v}` meets the "
                       f"+{TARGET_MARGIN}-point target on {met[v]}, `{base_name}` on {met[base_name]}; not run where "
                       f"`{base_name}` ran: {', '.join(missing) or 'none'}; on fewer than the protocol's "
                       f"{PROTOCOL_SEEDS} seeds: "
                       f"{', '.join(few) or 'none'}.")
        out.append("")
    return "\n".join(out) if out else "No variant of ours run beside its base yet.\n"


def margin_trend(first: tuple[float, float | None], last: tuple[float, float | None]) -> str:
    """How the margin (gap, its standard error) changes from the smallest set to the largest: "widens" or "narrows"
    only when the change exceeds two standard errors of the difference, so a change the training seeds' spread
    explains is not read as a trend."""
    change = last[0] - first[0]
    if first[1] is None or last[1] is None:
        return f"{change:+.1f} points; a 1-seed row, so the seeds' spread cannot tell a trend from noise"
    bound = 2 * math.hypot(first[1], last[1])
    verdict = {1: "widens with the number of tasks", -1: "narrows with the number of tasks",
               0: "no change beyond the seeds' spread"}[_beyond_spread(change, bound)]
    return f"{change:+.1f} points, two standard errors {bound:.1f}: {verdict}"


def _beyond_spread(change: float, bound: float) -> int:
    """+1 / -1 when `change` exceeds `bound` (two standard errors) upwards / downwards, 0 when the seeds' spread
    explains it: the one rule the variant table and the margin trend judge by."""
    return 1 if change > bound else -1 if change < -bound else 0


def scaling_table(rows: list[dict], summary: dict) -> str:
    """Success vs number of tasks on each chain of nested Tier S task sets at the one training budget the chain's
    sets share, and how our margin over the best peer measured on each set changes with it (the paper: MT-5 -> MT-12
    widened it from 25 to 32.5). Sets also trained at other budgets add a margin-per-budget table: at a fixed number
    of steps a bigger set gets fewer updates per task, so equal updates per task (steps / tasks) separates the two
    effects."""
    chains, tasks_of = nested_chains(rows)
    if not chains:
        return "Not measured yet: no Tier S task set contains another.\n"
    sections = [_chain_section(rows, summary, chain, tasks_of) for chain in chains]
    if len(chains) == 1:
        return sections[0]
    return "\n".join(f"### Sets nested in `{chain[-1]}`\n\n{md}" for chain, md in zip(chains, sections))


def _chain_section(rows: list[dict], summary: dict, chain: list[str], tasks_of: dict[str, set]) -> str:
    header = ["policy", *(f"{len(tasks_of[t])} tasks" for t in chain)]
    steps = chain_budget(rows, chain)
    out = []
    if steps is None:
        out.append("These sets (" + "; ".join(f"{len(tasks_of[t])} = `{t}`" for t in chain)
                   + ") share no training budget: margins per budget only.")
    else:
        out += _fixed_budget_tables(rows, summary, chain, tasks_of, steps, header)
    budgets = sorted({k[2] for k in summary if k[0] == "S" and k[1] in chain})
    if len(budgets) > 1:
        out += ["", f"`{HEADLINE['S']}` minus the best peer run on the same set at the same budget, by training "
                "budget (cells: margin in points (best peer; training steps per task, seeds ours/peer)):", "",
                "| training steps | " + " | ".join(header[1:]) + " |", "|" + "---|" * len(header)]
        for b in budgets:
            cells = []
            for t in chain:
                pol = summary.get(("S", t, b), {})
                m = _margin(pol, HEADLINE["S"])
                cells.append("" if m is None else f"{m[0]:+.1f} (`{m[2]}`; {b / len(tasks_of[t]):.0f}/task, "
                             f"{pol[HEADLINE['S']][2]}/{pol[m[2]][2]} seeds)")
            out.append(f"| {b} | " + " | ".join(cells) + " |")
        for ratio, points in equal_update_margins(summary, chain, tasks_of).items():
            out.append(f"\nAt equal updates per task ({ratio:.0f} steps per task) the margin goes "
                       + " -> ".join(f"{g:+.1f} ({n} tasks, {b} steps)" for n, b, g, _ in points)
                       + f" ({margin_trend(points[0][2:], points[-1][2:])}).")
    return "\n".join(out) + "\n"


def _fixed_budget_tables(rows: list[dict], summary: dict, chain: list[str], tasks_of: dict[str, set], steps: int,
                         header: list[str]) -> list[str]:
    at = {t: summary[("S", t, steps)] for t in chain}
    policies = sorted({p for t in chain for p in at[t] if not p.startswith(ABLATION_PREFIX)
                       and sum(p in at[u] for u in chain) > 1})
    out = [f"{steps} training steps for every set:", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for p in policies:
        out.append(f"| `{p}` | " + " | ".join(
            f"{at[t][p][0]:.1f} ({at[t][p][2]})" if p in at[t] else "" for t in chain) + " |")
    gaps = [(len(tasks_of[t]), *m) for t in chain if (m := _margin(at[t], HEADLINE["S"]))]
    if gaps:
        out.append(f"| `{HEADLINE['S']}` minus the best peer run on the set | " + " | ".join(
            next((f"{g:+.1f} (`{b}`)" for n, g, _, b in gaps if n == len(tasks_of[t])), "") for t in chain) + " |")
    common = sorted(tasks_of[chain[0]])
    out += ["", f"The same runs, success on the {len(common)} tasks every set shares ("
            + ", ".join(f"`{_short(t)}`" for t in common) + "), so the task mix does not change between columns:", "",
            "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for p in policies:
        cells = []
        for t in chain:
            runs = [r for r in rows if r["tier"] == "S" and r["tasks"] == t and r["policy"] == p and r["steps"] == steps]
            cells.append(f"{statistics.mean(r['per_task_success'][c] for r in runs for c in common):.1f}" if runs else "")
        out.append(f"| `{p}` | " + " | ".join(cells) + " |")
    out.append("")
    out.append("Cells: mean success in % (training seeds). Sets: " + "; ".join(
        f"{len(tasks_of[t])} = `{t}`" for t in chain) + ".")
    if len(gaps) > 1:
        (n0, g0, se0, _), (n1, g1, se1, _) = gaps[0], gaps[-1]
        out.append(f"Margin from {n0} to {n1} tasks: {g0:+.1f} -> {g1:+.1f} points "
                   f"({margin_trend((g0, se0), (g1, se1))}).")
    return out


def equal_update_margins(summary: dict, chain: list[str], tasks_of: dict[str, set]) -> dict[float, list[tuple]]:
    """{steps per task: [(n tasks, steps, margin, its standard error), ...] smallest set first} for every per-task
    budget at which at least two nested sets were run (each set's steps proportional to its number of tasks)."""
    by_ratio: dict[float, list[tuple]] = defaultdict(list)
    for (tier, tasks, steps), pol in summary.items():
        if tier == "S" and tasks in chain and (m := _margin(pol, HEADLINE["S"])):
            by_ratio[steps / len(tasks_of[tasks])].append((len(tasks_of[tasks]), steps, m[0], m[1]))
    return {ratio: sorted(points) for ratio, points in sorted(by_ratio.items())
            if len({n for n, _, _, _ in points}) > 1}


def missing(rows: list[dict], speed: list[dict], embodiments: list[dict] | None = None) -> list[str]:
    gaps = []
    embodiments = embodiments or []
    for name in ("aloha", "kitchen"):
        have = {r["policy"] for r in embodiments if r["embodiment"] == name}
        lacking = [p for p in ("discrete", "act", "diffusion") if p not in have]
        if lacking:
            gaps.append(f"embodiment `{name}`: no row for " + ", ".join(f"`{p}`" for p in lacking))
    if not any(r["embodiment"] == "aloha" and "insertion" in r["tasks"] for r in embodiments):
        gaps.append("ALOHA `insertion` and the two-task ALOHA run (`TASKS='transfer_cube,insertion'`): no policy "
                    "trained yet (the insertion expert works: README, Bimanual ALOHA)")
    gaps.append("LIBERO: installs beside this plugin in a venv of its own (hf-libero pins mujoco<3.4), but its scene "
                "meshes come from the Hub dataset lerobot/libero-assets, unreachable here: a reset fails "
                "(examples/libero_probe.sh)")
    sets = {(r["tier"], r["tasks"]) for r in rows}
    seeds = defaultdict(set)
    for r in rows:
        if not r["policy"].startswith(ABLATION_PREFIX):
            seeds[(r["tier"], r["tasks"], r["steps"], r["policy"])].add(r["seed"])
    if ("S", "mt10") not in sets:
        gaps.append("Tier S MT10")
    for group in ("medium", "hard"):
        if ("S", group) not in sets:
            gaps.append(f"Tier S LeRobot `{group}` group")
    if ("V", "mt10") not in sets:
        gaps.append("Tier V (vision) MT10: no run yet (`benchmark_success.py --tier V`, module docstring)")
    by_set = success_tables([r for r in rows if not r["policy"].startswith(ABLATION_PREFIX)])[1]
    unmatched = [f"Tier {k[0]} {k[1]} at {k[2]} steps (no {', '.join(f'`{p}`' for p in absent)})"
                 for k in sorted(by_set, key=lambda k: (k[0], k[2], k[1]))
                 if any(not is_peer(p) for p in by_set[k]) and (absent := peers_not_run(by_set, k))]
    if unmatched:
        gaps.append("peers not run beside ours, so the best peer there is only the best of those run: "
                    + ", ".join(unmatched))
    few = sorted(f"{p} on Tier {tier} {t} at {steps} steps" for (tier, t, steps, p), s in seeds.items()
                 if len(s) < PROTOCOL_SEEDS)
    if few:
        gaps.append(f"{PROTOCOL_SEEDS} training seeds (only 1-{PROTOCOL_SEEDS - 1} for: " + ", ".join(few) + ")")
    if not any(len(chain) >= 3 for chain in nested_chains(rows)[0]):
        gaps.append("nested task sets for success vs number of tasks (2 -> 5 -> 10)")
    base, _, by_setting = ablation_settings(rows)
    if not base:
        gaps.append("the paper's Table 5 ablations (chunk 16/32, codebook 256/512/1024, latent dim 32/64/128, "
                    "latent tokens 1/8/16); the harness runs them with `--variant ablation_NAME='<flags>'`")
    else:
        not_run = [f"{name} {v}" for name, _, values in ABLATION_FACTORS for v in values if (name, v) not in by_setting]
        if not_run:
            gaps.append("Table 5 ablation settings not run: " + ", ".join(not_run))
        thin = sorted({f"{name} {v}" for (name, v), group in by_setting.items()
                       if len({g["seed"] for g in group}) < PROTOCOL_SEEDS})
        if thin:
            gaps.append(f"Table 5 ablations with {PROTOCOL_SEEDS} training seeds (fewer for: " + ", ".join(thin) + ")")
    gaps.append("`vqbet`: LeRobot's VQ-BeT takes exactly one camera and no state-only input, so no Tier S row, and "
                "Tier V has two cameras")
    if not speed:
        gaps.append("the speed table")
    return gaps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--success", type=Path, action="append", default=[])
    parser.add_argument("--speed", type=Path)
    parser.add_argument("--speed_before", type=Path, help="the same speed setups measured at an older commit")
    parser.add_argument("--profile", type=Path, help="benchmark_speed.py --profile rows (top operators)")
    parser.add_argument("--speed_ab", type=Path, help="benchmark_speed.py --ab rows (setups timed side by side)")
    parser.add_argument("--latents", type=Path)
    args = parser.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(parents=True, exist_ok=True)
    for src, dst in [*((p, RESULTS / f"success_{i}.jsonl") for i, p in enumerate(args.success)),
                     (args.speed, RESULTS / "speed.jsonl"), (args.speed_before, RESULTS / "speed_before.jsonl"),
                     (args.profile, RESULTS / "profile.jsonl"), (args.speed_ab, RESULTS / "speed_ab.jsonl")]:
        if src is not None and src.exists() and src.resolve() != dst.resolve():
            shutil.copy(src, dst)
    every_row = [r for p in sorted(RESULTS.glob("success_*.jsonl")) for r in _load(p)]
    # Runs on other demonstrations (DART; going on past success) have their own tables; every other table is about
    # the protocol's plain demonstrations.
    dart_rows = [r for r in every_row if row_demos(r).expert_noise]
    past_success_rows = [r for r in every_row if row_demos(r).post_success_steps and not row_demos(r).expert_noise]
    all_rows = [r for r in every_row if row_demos(r) == PLAIN]
    rows = [r for r in all_rows if not r["policy"].startswith(ABLATION_PREFIX)]
    # Each inference setting is held against the success rows of its checkpoints' own demonstrations.
    every_inference_row = _load(RESULTS / "inference_settings.jsonl")
    inference_rows = [r for r in every_inference_row if row_demos(r) == PLAIN]
    dart_inference_rows = [r for r in every_inference_row if row_demos(r).expert_noise]
    speed = _load(RESULTS / "speed.jsonl")
    speed_before = _load(RESULTS / "speed_before.jsonl")
    before_after_md = before_after_table(speed_before, speed)
    if before_after_md:
        before_after_md = (
            "### Our own bottlenecks, before -> after\n\nThe breakdown above puts most of a paper-size chunk in DDIM "
            "denoising. Seven changes, each exact (tested against the computation it replaces): (1) each UNet block's "
            "FiLM layer reads [step embedding, observation] and the observation part (42 % of the UNet's weights at "
            "the paper size) is the same at every DDIM step; it is computed once per chunk "
            "(`FiLMResidualBlock1d.observation_film`, from `21282b1`). (2) The UNet's 1-D convolutions run as unfold + "
            "one matrix multiply on CPU (`GemmConv1d`): at batch 1 PyTorch sent these short-token inputs to its "
            "native `_slow_conv2d_forward` (the profile below, rows before `GemmConv1d`). (3) The same for its "
            "upsampling `ConvTranspose1d` layers (`GemmConvTranspose1d`: one matrix multiply + `F.fold`, from "
            "`d4328a8`), which ran in `slow_conv_transpose2d`. (4) Under `use_amp` (bf16 autocast) each of those GEMMs' "
            "weight matrices is cast once per chunk, not at every DDIM step (`gemm_weights_cast_once`, from "
            "`35482f9`): autocast reuses casts of leaf parameters only, and the matrix is a reshape of one. (5) The "
            "observation encoder's vision backbone runs on channels-last activations (from `8ba4cb5`): oneDNN's CPU "
            "convolutions are faster on them (EfficientNet-B3, batch 1, 224 x 224: 56 -> 50 ms in an interleaved A/B). "
            "(6) The step embedding's share of every FiLM layer is computed for all DDIM steps of a chunk in one "
            "matrix multiply (`LatentUnet1d.step_film`, from `0ea1192`), which reads those weights once per chunk "
            "instead of once per step. (7) With pretrained backbone weights (the default), inference runs a copy of "
            "the backbone with each frozen batch norm folded into its convolution (`fold_frozen_batchnorm_`, remade "
            "when a weight changes; from `77dce51`): a frozen norm is a per-channel affine map, and it cost a full "
            "pass over every activation (the `discrete (paper size ...)` rows at `3b887a2` run it unfolded; "
            "`, norms not folded` in the side-by-side table is the same model in one process). Not exact, and so "
            "an option (`--policy.int8_inference=true`, its own row in "
            "the speed table): the UNet's convolutions read int8 weights. The frozen text encoder "
            "was already cached per instruction. Rows hours apart ran on different sessions of this machine class, "
            "whose speed differs by more than these changes (`21282b1` -> `1a48e12` changed no package code), so "
            "compare only rows measured together.\n\n"
            + before_after_md)
    profile_md = profile_table(_load(RESULTS / "profile.jsonl"))
    error_rows = _load(RESULTS / "error_per_task.jsonl")
    if profile_md:
        profile_md = (
            "### Where the time goes (torch.profiler)\n\nAt batch 1 PyTorch's CPU dispatch runs `nn.Conv1d` on "
            "the UNet's inputs (a few latent tokens, up to 2048 input channels) through its native "
            "`_slow_conv2d_forward` rather than oneDNN; the rows at the older commit show it. With `GemmConv1d` the "
            "same layers are single GEMMs (`aten::addmm`) and the upsampling layers GEMM + fold (`GemmConvTranspose1d`, "
            "rows at `8173e28`: `slow_conv_transpose2d` is gone); each reads its weights once per DDIM step (the "
            "observation's FiLM weights once per chunk):\n\n" + profile_md)
    embodiments = _load(RESULTS / "embodiments.jsonl")
    success_md, summary = success_tables(rows) if rows else ("No success runs yet.\n", {})
    headline_md, headline_verdict = headline_table(summary)
    headline_intro = ("Ours is, per tier, "
                      + ", ".join(f"Tier {t} `{n}` ({PEER_NOTES[n]})" for t, n in HEADLINE.items())
                      + ". Each is the variant with the best record on its tier in the variant table below (not ahead of "
                      "its base on every set; a variant that is only level with it on the same seeds does not "
                      "replace it), picked on the same evaluation episodes it is scored on (no held-out "
                      "selection), so its margin leans high; a variant run on only some of the tier's sets stays in "
                      "the variant table. `peers not run here`: the peers, and the re-tuned settings of a peer, that "
                      "ran elsewhere on the tier but not on that set, so that its best peer is only the best of those "
                      "run (a setting that another setting of the same peer beat wherever both ran is not listed).")
    figs = []
    if rows:
        figs += [success_plot(rows, FIGURES / f"tier_{t.lower()}_success_per_task.png", t) for t in ("S", "V")]
    scaling_fig = scaling_plot(rows, summary, FIGURES / "tier_s_success_vs_tasks.png") if rows else None
    fig_md = "\n".join(f"![{f.stem}](examples/figures/{f.name})" for f in figs if f)
    scaling_md = scaling_table(rows, summary) + (
        f"\n![{scaling_fig.stem}](examples/figures/{scaling_fig.name})\n" if scaling_fig else "")
    doc = f"""# Benchmarks

Generated by `python examples/benchmark_report.py` from the JSON lines in `examples/results/` (each written by
the harness command named next to it); do not edit by hand.

## Protocol

- Data: MetaWorld v3 scripted-expert demonstrations, 20 successful ones per task (the paper's protocol), written by
  `python -m lerobot_discrete_policy.metaworld_demos --layout state` (Tier S: `observation.state` = hand xyz +
  gripper, `observation.environment_state` = the 39-D MetaWorld state, the instruction as `task`).
- Training: stock `lerobot-train`, the same dataset, steps, batch size and seed for every policy; every policy
  predicts 16-action chunks and executes 8; one size class for all (transformer width 128, UNet [64,128,256]);
  no pretrained weights anywhere (none can be downloaded here). Per-policy details:
  `examples/benchmark_success.py`'s docstring.
  Tier V: `--layout cameras --cameras corner2,corner3 --image_size N --no_environment_state` (two fixed cameras,
  hand xyz + gripper, the instruction; objects only in the images).
- Evaluation: stock `lerobot-eval --env.type=metaworld_cameras` (this plugin's MetaWorld env; Tier S
  `--env.cameras=[]`, state only; Tier V the same two cameras at the same size), 10 episodes per task, env seeds from
  1000, episodes of 200 steps (the slowest expert demo: 138).
- Wall times (`train s`, `eval s`) are those of runs that shared the 2 cores with other runs and analysis jobs:
  compare them loosely, and only between rows with the same `runs x threads` (3x1: three runs in parallel with one
  torch thread each; counted from the lerobot runs live on the machine, or in rows older than that count the
  harness's `--jobs`, which misses a second harness beside it), and on one host: each row's JSON line records its
  `machine`, and hosts of this class differ in CPU (Tier V's `_nl1` trained 1500 steps in ~1720 s two at a time on an
  AVX-512 EPYC, ~7200 s on an AVX2-only one), so where a row's seeds ran on more than one host its `train s` cell
  gives one mean per host, named by CPU ("CPU not recorded": rows from before `machine` named it); the speed table
  below is measured with nothing else running.
- Harness: `python examples/benchmark_success.py --tasks <set> --seeds 1,2,3 --steps N --out DIR` (one command per
  table; re-running skips finished runs).

## Success

### Headline: ours against the best peer

{headline_intro}

{headline_md}
{success_md}
{fig_md}

## Success vs number of tasks (Tier S, nested task sets)

{scaling_md}
## Our variants against `{ABLATION_BASE}` (same set, same budget)

{variant_table(summary)}
## The paper's ablations (Table 5) on Tier S

{ablation_table(all_rows)}

## Speed (two 224x224 cameras, batch 1, random weights)

Setups: `discrete (paper size)` = the defaults (EfficientNet-B3 as the default ImageNet weights build it, with
frozen batch norms, read from a random-valued weights file; a random-weight DistilBERT-base with BERT's uncased
tokenizer, hidden 512, encoder 4 / decoder 7 layers, codebook 1024 x 128, 8 latent tokens, chunk 32 of which 16 are
executed, DDIM-10, UNet [256,512,1024]); `, from-scratch backbone` = the same with `pretrained_backbone_weights=None`
(GroupNorm in place of the frozen norms, as the success tiers train): every row measured before 2026-12-16 19:00 UTC
was this one, under the name without the suffix (renamed in the results files: `setup_renamed_from`);
`discrete (paper size + ResNet18)` = the same with Diffusion Policy's default backbone (ResNet18 from scratch,
GroupNorm; training throughput at equal backbone); `+ DDIM-5` / `+ use_amp`: the paper-size model with 5
DDIM steps / under LeRobot's `use_amp` (bf16 autocast on CPU, as `lerobot-eval --policy.use_amp=true` runs it),
`act (default + use_amp)` likewise; `, whole chunk executed`: all 32 actions of each chunk run before the next
(`--policy.n_action_steps=32`), half the chunks per action, as ACT runs its whole 100-action chunk (what re-planning
half as often costs in success: the `whole_chunk` rows below); `discrete (CPU flag set)` =
examples/cpu_policy_flags.sh with the offline MiniLM; LeRobot's policies at their 0.6.1 defaults (ResNet18 backbones for `diffusion` and `act`, CLIP ViT-B/16's
architecture for `multi_task_dit`), random weights. Per executed action = all `select_action` calls of the rollout
(chunk-predicting and queue-popping) divided by their number.

{speed_table(speed)}
{ab_table(_load(RESULTS / "speed_ab.jsonl"))}
### What the inference settings cost in success (same checkpoints, same env seeds)

{inference_settings_table(every_inference_row)}
#### Success against the execution horizon, ours and the peers

{horizon_table(inference_rows, all_rows)}
{before_after_md}
{profile_md}
## Stage-2 probe (a trained checkpoint's cached latents and denoiser condition, 1 in 10 frames held out)

{probe_table(_load(RESULTS / "stage2_probe.jsonl"))}
## Where our actions go wrong, per task (stage 1 vs stage 2)

{error_table(error_rows, every_row)}
### What the VQ-VAE decoder reads: the codes or the observation

{decoder_reliance_table(error_rows, every_row)}
### How assembly-v3 fails in closed loop

{assembly_failure_table(_load(RESULTS / "assembly_failures.jsonl"), every_row)}
### Training on DART demonstrations (expert noise)

The failures above are a closed-loop drift that clean demonstrations never show a way back from. DART (Laskey et
al., 2017): `python -m lerobot_discrete_policy.metaworld_demos --expert_noise SIGMA` executes the scripted
expert's hand displacement with Gaussian noise (std SIGMA, actions in [-1, 1]) and records the expert's own clean
action at every state the noisy execution reached; the same 20 successful demonstrations per task, from the
same initial states where the noisy episode still succeeds. Every policy trains on the same such dataset. This is
a way of collecting data, not a policy setting: the headline and the success tables keep the plain
demonstrations of the protocol. Where the DART checkpoints' actions go wrong on their own training frames: the
tables marked DART in "Where our actions go wrong, per task" above.

{demos_table(dart_rows, all_rows, "--expert_noise 0.2", "DART")}
#### Success against the execution horizon on DART demonstrations

The same checkpoints evaluated at other `n_action_steps` (`examples/benchmark_inference.py --expert_noise`; the
per-seed rows are in the inference settings table), beside the plain demonstrations' horizon table above.

{horizon_table(dart_inference_rows, dart_rows)}
### How reach-v3 fails in closed loop

{reach_failure_table(_load(RESULTS / "reach_failures.jsonl"), every_row)}
### How pick tasks lose the object in closed loop

{grasp_failure_table(_load(RESULTS / "grasp_failures.jsonl"), every_row)}
### Training on demonstrations that go on past success

The demonstrations stop at the first step MetaWorld counts as a success, a threshold (reach-v3: within 5 cm of
the goal), so none shows the hand inside it or coming to rest, and the chunks predicted from their last frames are
mostly padding. `python -m lerobot_discrete_policy.metaworld_demos --post_success_steps K` records the expert
acting on for K more steps; the frames before the first success are those of the plain demonstrations (the same
seeded episodes). Every policy trains on the same such dataset. A way of collecting data, not a policy setting: the
headline and the success tables keep the protocol's demonstrations.

{demos_table(past_success_rows, all_rows, "--post_success_steps 16", "past success")}
### What Tier V's cameras show of the goal

{goal_marker_table(_load(RESULTS / "goal_pixels.jsonl"), all_rows)}
## Latent space (Tier S, MT10 models; issue 5)

{latent_table(args.latents)}
## Skill composition (paper §Skill Composition)

{composition_table(RESULTS / "skill_composition.json", all_rows)}
## Franka and bimanual embodiments in simulation (issue 6)

Scripted-expert demonstrations (20 successful episodes per task; the expert row is its success over every episode
it was tried on), stock `lerobot-train` for each policy on the same data, steps, batch and seed, stock
`lerobot-eval` on this plugin's env for the embodiment (the dataset's own cameras and resolution). `aloha`:
gym-aloha's bimanual ViperX scene, four cameras (top, angle, both wrists) at 48x64, 14-D joint-position actions,
400-step episodes (`aloha_demos`, `--env.type=aloha_cameras`). `kitchen`: FrankaKitchen DROID-style, two external
cameras at 64x64, 9-D joint state, 7-D end-effector velocity actions, 160-step episodes (`kitchen_demos`,
`--env.type=franka_kitchen`). Discrete Policy: the CPU flag set + `--policy.prediction_type=sample`; ACT: the
MetaWorld benchmarks' size class, no pretrained backbone.

{embodiment_table(embodiments)}
## Not measured yet

""" + "\n".join(f"- {g}" for g in missing(all_rows, speed, embodiments)) + "\n"
    (REPO / "BENCHMARKS.md").write_text(doc)
    readme = REPO / "README.md"
    text = readme.read_text()
    if README_START in text and summary:
        lines = []
        for (tier, tasks, steps), pol in summary.items():
            cells = ", ".join(f"`{p}` {m:.1f} % ({n} seed{'s' * (n > 1)})"
                              for p, (m, _, n) in sorted(pol.items(), key=lambda kv: -kv[1][0]))
            lines.append(f"- Tier {tier} `{tasks}` ({steps} steps), mean success over tasks: {cells}")
        block = README_START + "\n" + headline_verdict + "\n\n" + "\n".join(lines) + "\n(copied from BENCHMARKS.md by examples/benchmark_report.py)\n" + README_END
        text = re.sub(re.escape(README_START) + ".*?" + re.escape(README_END), lambda _: block, text, flags=re.S)
        readme.write_text(text)
    print("wrote BENCHMARKS.md")


if __name__ == "__main__":
    main()
