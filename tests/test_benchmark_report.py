"""The benchmark report turns measured JSON lines into tables without inventing or dropping numbers."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import benchmark_report  # noqa: E402
from benchmark_report import (  # noqa: E402
    HEADLINE,
    INFERENCE_ONLY_OF,
    VARIANT_BASES,
    ab_table,
    ablation_table,
    assembly_failure_table,
    composition_table,
    decoder_reliance_table,
    demos_table,
    embodiment_table,
    error_table,
    goal_marker_table,
    grasp_failure_table,
    horizon_table,
    inference_settings_table,
    margin_trend,
    missing,
    probe_table,
    profile_table,
    reach_failure_table,
    scaling_table,
    speed_floors,
    speed_table,
    success_tables,
    variant_table,
)

OURS = HEADLINE["S"]  # ours in the Tier S tables


def _row(policy, seed, a, b):
    return {"tier": "S", "tasks": "reach-v3,push-v3", "policy": policy, "seed": seed, "steps": 10, "batch_size": 4,
            "eval_episodes_per_task": 10, "per_task_success": {"reach-v3": a, "push-v3": b},
            "mean_success": (a + b) / 2, "train_s": 1.0, "eval_s": 2.0, "train_cmd": "lerobot-train ...",
            "eval_cmd": "lerobot-eval ...", "date": "d", "machine": "m", "commit": "c", "jobs": 2, "threads": 1}


def test_success_table_means_spread_and_gap():
    rows = [_row("discrete", 1, 80, 60), _row("discrete", 2, 60, 40), _row("act", 1, 50, 30)]
    md, summary = success_tables(rows)
    mean, spread, n = summary[("S", "reach-v3,push-v3", 10)]["discrete"]
    assert (mean, n) == (60.0, 2) and round(spread, 1) == 14.1  # sd of (70, 50)
    assert summary[("S", "reach-v3,push-v3", 10)]["act"] == (40.0, None, 1)
    assert "| `act` | 50 | 30 | **40.0** | n/a (1 seed) | 1 |" in md
    assert "| `discrete` | 70 | 50 | **60.0** | 14.1 | 1,2 | 1 | 2 | 2x1 |" in md
    assert "`discrete` minus the best peer (`act`): **+20.0 points** (meets the +10-point target on 2 seeds, fewer than the protocol's 3)." in md
    gaps = missing(rows, [])
    assert any("3 training seeds" in g and "discrete on Tier S reach-v3,push-v3" in g for g in gaps)
    assert any("Tier S MT10" in g for g in gaps) and any("speed table" in g for g in gaps)
    assert any("Tier V (vision) MT10" in g for g in gaps)


def test_success_table_says_how_each_seed_shared_the_cpu():
    rows = [{**_row("discrete", 2, 60, 40), "jobs": 3}, _row("discrete", 1, 80, 60), _row("act", 1, 50, 30)]
    md, _ = success_tables(rows)  # seed 2's run finished first
    assert "| `discrete` | 70 | 50 | **60.0** | 14.1 | 1,2 | 1 | 2 | 2x1,3x1 |" in md  # in seed order
    # A measured count (two harnesses of --jobs 1 side by side) wins over the harness's own flag.
    rows[2] = {**rows[2], "jobs": 1, "runs_seen": 2}
    md, _ = success_tables(rows)
    assert "| `act` | 50 | 30 | **40.0** | n/a (1 seed) | 1 | 1 | 2 | 2x1 |" in md and ", 2 runs in parallel" in md
    assert "| seeds | train s | eval s | runs x threads | note |" in md


def test_train_seconds_are_averaged_per_host_where_seeds_ran_on_two():
    avx512, avx2 = "x86_64 AMD EPYC (AVX-512), 2 cores, no GPU", "x86_64 AMD EPYC (AVX2), 2 cores, no GPU"
    rows = [{**_row("discrete", 1, 80, 60), "machine": avx2, "train_s": 7000.0},
            {**_row("discrete", 2, 60, 40), "machine": avx2, "train_s": 6000.0},
            {**_row("discrete", 3, 70, 50), "machine": avx512, "train_s": 1700.0},
            {**_row("act", 1, 50, 30), "machine": avx512, "train_s": 900.0}]
    md, _ = success_tables(rows)
    assert "| 1,2,3 | 6500 (AMD EPYC (AVX2)) / 1700 (AMD EPYC (AVX-512)) | 2 | 2x1 |" in md
    assert "| n/a (1 seed) | 1 | 900 | 2 | 2x1 |" in md  # one host: one mean, no label
    rows[3:] = [{**_row("act", 1, 50, 30), "machine": "x86_64, 2 cores, no GPU", "train_s": 800.0},
                {**_row("act", 2, 50, 30), "machine": avx512, "train_s": 900.0}]
    md, _ = success_tables(rows)
    assert "| 1,2 | 800 (CPU not recorded) / 900 (AMD EPYC (AVX-512)) |" in md  # rows from before the CPU was named


def test_speed_ratios_are_computed_from_the_rows():
    common = {"chunks_timed": 3, "chunk_p90_ms": 1.0, "peak_rss_MB": 1.0, "params_M": 1.0, "date": "d",
              "machine": "m", "torch_threads": 2, "train_batch_size": 8, "command": "python examples/benchmark_speed.py"}
    rows = [
        {**common, "setup": "discrete (paper size)", "n_action_steps": 16, "chunk_p50_ms": 160.0, "per_action_ms": 10.0,
         "train_stage1_samples_per_s": 4.0, "train_stage2_samples_per_s": 8.0},
        {**common, "setup": "diffusion (default, DDPM-100)", "n_action_steps": 8, "chunk_p50_ms": 8000.0,
         "per_action_ms": 1000.0, "train_samples_per_s": 2.0},
        {**common, "setup": "act (default)", "n_action_steps": 100, "chunk_p50_ms": 100.0, "per_action_ms": 2.0,
         "train_samples_per_s": 2.0},
    ]
    md = speed_table(rows)
    assert ("- `discrete (paper size)`, per executed action: **100.0x** faster than LeRobot's default Diffusion "
            "Policy (target 100x: met); **5.0x** ACT's time (target within 3x: missed).") in md
    assert "stage 1 2.00x, stage 2 4.00x" in md
    assert "same ResNet18" not in md  # no equal-backbone row measured: no equal-backbone verdict

    rows.append({**common, "setup": "discrete (paper size + ResNet18)", "n_action_steps": 16, "chunk_p50_ms": 100.0,
                 "per_action_ms": 7.0, "train_stage1_samples_per_s": 1.0, "train_stage2_samples_per_s": 6.0,
                 "date": "later", "command": "python examples/benchmark_speed.py --only 'discrete (paper size + ResNet18)'"})
    md = speed_table(rows)
    assert "(the same ResNet18 for both, a backbone per camera): stage 1 0.50x, stage 2 3.00x (target at equal " \
           "backbone: at least 1x: missed)" in md
    # Each run of the script is named with its own date and command.
    assert "Measured (`discrete (paper size + ResNet18)`) later on m" in md and "Measured (`discrete (paper size)`, " in md


def test_inference_settings_are_held_against_the_peers_and_amp_against_acts_amp():
    common = {"chunks_timed": 3, "chunk_p90_ms": 1.0, "peak_rss_MB": 1.0, "params_M": 1.0, "date": "d",
              "machine": "m", "torch_threads": 2, "train_batch_size": 8, "command": "python examples/benchmark_speed.py",
              "n_action_steps": 16, "chunk_p50_ms": 1.0, "train_samples_per_s": 1.0}
    rows = [
        {**common, "setup": "diffusion (default, DDPM-100)", "per_action_ms": 1000.0},
        {**common, "setup": "act (default)", "per_action_ms": 2.0},
        {**common, "setup": "act (default + use_amp)", "per_action_ms": 1.0, "use_amp": True},
        {**common, "setup": "discrete (paper size + DDIM-5)", "per_action_ms": 20.0, "use_amp": False},
        {**common, "setup": "discrete (paper size + use_amp)", "per_action_ms": 5.0, "use_amp": True},
    ]
    md = speed_table(rows)
    assert ("- `discrete (paper size + DDIM-5)`, per executed action: **50.0x** faster than LeRobot's default "
            "Diffusion Policy (target 100x: missed); **10.0x** ACT's time (target within 3x: missed).") in md
    assert ("- `discrete (paper size + use_amp)`, per executed action: **200.0x** faster than LeRobot's default "
            "Diffusion Policy (target 100x: met); **2.5x** ACT's time (target within 3x: met); **5.0x** ACT with "
            "`use_amp`'s time (target within 3x: missed).") in md


def test_inference_settings_pair_each_seed_with_its_recorded_evaluation():
    def line(seed, setting, flags, mean, recorded):
        return {"tier": "S", "tasks": "mt10", "steps": 4000, "policy": "discrete:x0_s1half", "seed": seed,
                "setting": setting, "flags": flags, "mean_success": mean, "recorded_mean_success": recorded,
                "eval_cmd": "lerobot-eval --policy.path=p --output_dir=o_ddim5 --policy.num_inference_steps=5",
                "date": "2026-12-16 07:30 UTC", "commit": "abc"}
    rows = [line(1, "ddim5", "--policy.num_inference_steps=5", 70, 75),
            line(2, "ddim5", "--policy.num_inference_steps=5", 72, 71),
            line(3, "ddim5", "--policy.num_inference_steps=5", 80, 83),
            line(1, "ddim10", "", 75, 75)]
    md = inference_settings_table(rows)
    # diffs -5, +1, -3: mean -2.3, sd 3.06 -> 2 SE 3.5
    assert ("| Tier S `mt10`, `discrete:x0_s1half`, 4000 steps | ddim5 | `--policy.num_inference_steps=5` | 1,2,3 | "
            "70 (75), 72 (71), 80 (83) | **74.0** | 76.3 | -2.3 | 3.5 |") in md
    assert "| ddim10 | `(none)` | 1 | 75 (75) | **75.0** | 75.0 | +0.0 | n/a (1 seed) |" in md
    assert "Not measured yet" in inference_settings_table([])
    dart = inference_settings_table(rows + [{**line(1, "ddim5", "--policy.num_inference_steps=5", 60, 65),
                                             "expert_noise": 0.2}])
    assert ("| Tier S `mt10`, DART demos (expert noise 0.2), `discrete:x0_s1half`, 4000 steps | ddim5 | "
            "`--policy.num_inference_steps=5` | 1 | 60 (65) |") in dart
    assert "| 1,2,3 | 70 (75), 72 (71), 80 (83) | **74.0** |" in dart


def test_embodiment_table_shows_expert_and_policies_per_task():
    common = {"embodiment": "kitchen", "tasks": "light switch,slide cabinet", "episodes_per_task": 10, "steps": 100,
              "batch_size": 8, "train_s": 5.0, "eval_s": 6.0, "commit": "c", "date": "d", "command": "job",
              "expert_success": {"light switch": 100.0, "slide cabinet": 50.0}}
    rows = [{**common, "policy": "act", "per_task_success": {"light switch": 20.0, "slide cabinet": 0.0},
             "mean_success": 10.0},
            {**common, "policy": "discrete", "per_task_success": {"light switch": 90.0, "slide cabinet": 40.0},
             "mean_success": 65.0}]
    md = embodiment_table(rows)
    assert "| scripted expert (demo generation) | 100 % | 50 % | | | | |" in md
    lines = md.splitlines()
    discrete = lines.index("| `discrete` | 90 % | 40 % | 65.0 % | 100 x 8 | 5 | 6 |")
    assert discrete < lines.index("| `act` | 20 % | 0 % | 10.0 % | 100 x 8 | 5 | 6 |")  # best first
    assert embodiment_table([]).startswith("Not measured yet")
    assert "reward stage" not in md  # FrankaKitchen's reward is success itself


def test_embodiment_table_counts_the_aloha_reward_stages_reached():
    row = {"embodiment": "aloha", "tasks": "transfer_cube", "episodes_per_task": 4, "steps": 100, "batch_size": 8,
           "train_s": 5.0, "eval_s": 6.0, "commit": "c", "date": "d", "command": "job", "policy": "discrete",
           "expert_success": {"transfer_cube": 56.0}, "per_task_success": {"transfer_cube": 25.0},
           "mean_success": 25.0, "max_rewards": {"transfer_cube": [2.0, 0.0, 4.0, 2.0]}}
    md = embodiment_table([row])
    assert "Highest reward stage each episode reached" in md
    assert "| `discrete` | 0:1 2:2 4:1 |" in md


def _mt_row(policy, seed, a, b, flags, tasks="reach-v3,push-v3"):
    row = _row(policy, seed, a, b)
    base = "--policy.chunk_size=16 --policy.codebook_size=256 --policy.latent_dim=32 --policy.n_latent=8"
    row.update(tasks=tasks, train_cmd=f"lerobot-train {base} --policy.prediction_type=sample {flags} --dataset.root=x")
    return row


def test_ablation_table_reads_the_changed_factor_from_each_command():
    rows = [_mt_row("discrete:x0", 1, 60, 40, ""), _mt_row("discrete:x0", 2, 80, 60, ""),
            _mt_row("discrete:ablation_chunk32", 1, 90, 70, "--policy.chunk_size=32"),
            _mt_row("discrete:ablation_tokens1", 1, 20, 0, "--policy.n_latent=1")]
    md = ablation_table(rows)
    # the base (mean of seeds 1, 2) counts under every factor; chunk 32 is the paper's better value
    assert "| chunk size | 16 (base) | 70 | 50 | **60.0** | 14.1 | 1,2 |" in md
    assert "| chunk size | 32 | 90 | 70 | **80.0** | n/a | 1 |" in md
    # the base's seeds differ by 20 points (sd 14.1): chunk 32's +20 is inside 2 sd, tokens 1's -50 is not
    assert ("- chunk size: the paper's best is 32; here 16: 60.0, 32: 80.0 -> **not reproduced** (a difference "
            "counts beyond 28.3 points, 2 sd of the base's seeds)") in md
    assert "- latent tokens: the paper's best is 8; here 1: 10.0, 8: 60.0 -> **reproduced**" in md
    assert "worse than the base: 1" in md
    assert "- `discrete:ablation_chunk32` seed 1: `--policy.chunk_size=32` (d, commit c)" in md
    assert "| codebook size | 512 |" in md and "not run" in md
    assert md.splitlines()[2].count("|") == next(line for line in md.splitlines() if "| 512 |" in line).count("|")
    gaps = missing(rows, [])
    assert any("settings not run" in g and "codebook size 512" in g and "latent dim 64" in g for g in gaps)
    assert any("3 training seeds (fewer for:" in g and "chunk size 32" in g for g in gaps)


def test_scaling_table_follows_the_margin_over_nested_task_sets():
    rows = [_mt_row(OURS, 1, 60, 40, ""), _mt_row("diffusion", 1, 50, 50, ""),
            {**_mt_row(OURS, 1, 60, 40, ""), "tasks": "reach-v3", "per_task_success": {"reach-v3": 70},
             "mean_success": 70.0},
            {**_mt_row("diffusion", 1, 60, 40, ""), "tasks": "reach-v3", "per_task_success": {"reach-v3": 65},
             "mean_success": 65.0}]
    md = scaling_table(rows, success_tables(rows)[1])
    assert "| policy | 1 tasks | 2 tasks |" in md
    assert f"| `{OURS}` | 70.0 (1) | 50.0 (1) |" in md
    assert "| +5.0 (`diffusion`) | +0.0 (`diffusion`) |" in md
    assert "+5.0 -> +0.0 points (-5.0 points; a 1-seed row, so the seeds' spread cannot tell a trend from noise)" in md
    common = md[md.index("tasks every set shares"):]
    assert f"| `{OURS}` | 70.0 | 60.0 |" in common and "| `diffusion` | 65.0 | 50.0 |" in common


def test_runs_of_different_lengths_are_separate_tables_and_equal_updates_per_task_are_compared():
    one = lambda policy, mean, steps, seed=1: {  # noqa: E731
        **_mt_row(policy, seed, 0, 0, ""), "tasks": "reach-v3", "per_task_success": {"reach-v3": mean},
        "mean_success": mean, "steps": steps}
    two = lambda policy, a, b, steps, seed=1: {**_mt_row(policy, seed, a, b, ""), "steps": steps}  # noqa: E731
    rows = [one(OURS, 70, 10), one("diffusion", 60, 10),  # 10 steps per task
            two(OURS, 40, 20, 10), two("diffusion", 40, 30, 10),  # 5 per task
            two(OURS, 90, 70, 20), two(OURS, 70, 50, 20, seed=2), two("diffusion", 60, 40, 20)]
    md, summary = success_tables(rows)
    # the 20-step runs are their own table, never averaged with the 10-step ones
    assert summary[("S", "reach-v3,push-v3", 10)][OURS] == (30.0, None, 1)
    assert summary[("S", "reach-v3,push-v3", 20)][OURS][0] == 70.0
    assert md.index("(2 tasks, 10 steps)") < md.index("(2 tasks, 20 steps)")
    scaling = scaling_table(rows, summary)
    # the curve compares sets at the budget all of them share
    assert scaling.startswith("10 training steps for every set:")
    assert f"| `{OURS}` | 70.0 (1) | 30.0 (1) |" in scaling and "+10.0 -> -5.0 points (-15.0 points; a 1-seed" in scaling
    assert "| 20 |  | +20.0 (`diffusion`; 10/task, 2/1 seeds) |" in scaling
    assert ("At equal updates per task (10 steps per task) the margin goes +10.0 (1 tasks, 10 steps) -> "
            "+20.0 (2 tasks, 20 steps) (+10.0 points; a 1-seed") in scaling
    assert any(f"{OURS} on Tier S reach-v3,push-v3 at 20 steps" in g for g in missing(rows, []))


def test_each_set_that_tops_a_nesting_is_its_own_chain_even_without_a_shared_budget():
    hard = ("assembly-v3", "hand-insert-v3", "pick-out-of-hole-v3", "pick-place-v3")
    def run(policy, tasks, mean, steps):
        return {**_mt_row(policy, 1, 0, 0, ""), "tasks": ",".join(tasks), "steps": steps, "mean_success": mean,
                "per_task_success": {t: mean for t in tasks}}
    rows = [run(OURS, ("reach-v3",), 70, 10), run("diffusion", ("reach-v3",), 65, 10),
            _mt_row(OURS, 1, 60, 40, ""), _mt_row("diffusion", 1, 50, 50, ""),
            run(OURS, hard[:2], 50, 10), run("diffusion", hard[:2], 20, 10),  # 5 steps per task
            run(OURS, hard, 40, 20), run("diffusion", hard, 20, 20)]  # 5 steps per task
    md = scaling_table(rows, success_tables(rows)[1])
    # the bigger chain first
    hard_md, mt_md = md.split("### Sets nested in `reach-v3,push-v3`")
    assert hard_md.startswith("### Sets nested in `assembly-v3,hand-insert-v3,pick-out-of-hole-v3,pick-place-v3`")
    assert "| +5.0 (`diffusion`) | +0.0 (`diffusion`) |" in mt_md and "assembly" not in mt_md
    assert "share no training budget" in hard_md and "2 = `assembly-v3,hand-insert-v3`" in hard_md
    assert ("At equal updates per task (5 steps per task) the margin goes +30.0 (2 tasks, 10 steps) -> "
            "+20.0 (4 tasks, 20 steps) (-10.0 points; a 1-seed") in hard_md


def test_the_margin_widens_only_beyond_two_standard_errors_of_the_seeds_spread():
    def one(policy, seed, mean):
        return {**_mt_row(policy, seed, 0, 0, ""), "tasks": "reach-v3", "per_task_success": {"reach-v3": mean},
                "mean_success": mean}
    def two(policy, seed, mean):
        return {**_mt_row(policy, seed, mean, mean, "")}
    small = [one(OURS, 1, 70), one(OURS, 2, 72), one("diffusion", 1, 60), one("diffusion", 2, 62)]
    tight = [two(OURS, 1, 80), two(OURS, 2, 84), two("diffusion", 1, 50), two("diffusion", 2, 54)]
    md = scaling_table(small + tight, success_tables(small + tight)[1])
    # gap +10 (se 1.41) -> +30 (se 2.83): the change of +20 exceeds 2 * hypot(1.41, 2.83) = 6.3
    assert "+10.0 -> +30.0 points (+20.0 points, two standard errors 6.3: widens with the number of tasks)" in md
    noisy = [two(OURS, 1, 60), two(OURS, 2, 104), two("diffusion", 1, 50), two("diffusion", 2, 54)]
    md = scaling_table(small + noisy, success_tables(small + noisy)[1])
    assert "+10.0 -> +30.0 points (+20.0 points, two standard errors 44.3: no change beyond the seeds' spread" in md
    assert margin_trend((30.0, 2.0), (10.0, 2.0)).endswith("narrows with the number of tasks")


def test_variant_table_compares_each_variant_with_discrete_x0_on_the_same_set_and_budget():
    rows = [_mt_row("discrete:x0", 1, 60, 40, ""), _mt_row("discrete:x0", 2, 62, 42, ""),
            _mt_row("discrete:x0_s1half", 1, 80, 60, ""), _mt_row("discrete:x0_s1half", 2, 84, 64, ""),
            _mt_row("discrete:x0_exec4", 1, 50, 50, ""), _mt_row("diffusion", 1, 10, 10, ""),
            _mt_row("discrete:x0_cb128", 1, 60, 40, ""), _mt_row("discrete:x0_cb128", 2, 66, 46, ""),
            {**_mt_row("discrete:x0_s1half", 1, 90, 90, ""), "steps": 20}]  # no x0 row at 20 steps: not compared
    md = variant_table(success_tables(rows)[1])
    # x0 51 (sd 1.41), s1half 72 (sd 2.83): +21 against 2 * sqrt(2/2 + 8/2) = 4.5
    assert "| S | `reach-v3,push-v3` | 10 | 51.0 (2) | 72.0 (2) | +21.0 | 4.5 | better |" in md
    assert "| S | `reach-v3,push-v3` | 10 | 51.0 (2) | 50.0 (1) | -1.0 |  | n/a (a 1-seed row) |" in md
    # cb128 53 (sd 4.24): +2 against 2 * sqrt(2/2 + 18/2) = 6.3, a positive difference but not a better one
    assert "| S | `reach-v3,push-v3` | 10 | 51.0 (2) | 53.0 (2) | +2.0 | 6.3 | within the seeds' spread |" in md
    better = "Better (beyond two standard errors) on 1 of 1 (set, budget) pairs; a positive difference on 1."
    assert md.count(better) == 1
    assert md.count("on 0 of 1 (set, budget) pairs; a positive difference on 1.") == 1
    assert md.count("on 0 of 1 (set, budget) pairs; a positive difference on 0.") == 1
    assert "| 20 |" not in md and "diffusion" not in md.split("against")[0]


def test_variant_table_counts_the_target_met_against_the_best_peer_and_names_the_sets_the_variant_lacks():
    rows = [_mt_row("discrete:x0_cb128", 1, 60, 40, ""), _mt_row("discrete:x0_cb128", 2, 62, 42, ""),
            _mt_row("discrete:x0", 1, 60, 40, ""), _mt_row("discrete:x0", 2, 62, 42, ""),
            _mt_row("discrete:x0_s1half", 1, 80, 60, ""), _mt_row("discrete:x0_s1half", 2, 84, 64, ""),
            _mt_row("act", 1, 60, 50, ""), _mt_row("act", 2, 60, 50, ""),
            {**_mt_row("discrete:x0", 1, 60, 40, ""), "steps": 20}]  # the base alone at 20 steps
    md = variant_table(success_tables(rows)[1])
    # s1half 72 against act 55: +17 (met); x0 51: -4 (missed)
    assert ("Against the best peer on the 1 of these pairs a peer ran on: `discrete:x0_s1half` meets the +10-point "
            "target on 1, `discrete:x0` on 0; not run where `discrete:x0` ran: Tier S `reach-v3,push-v3` at 20 "
            "steps; on fewer than the protocol's 3 seeds: Tier S `reach-v3,push-v3` at 10 steps (2 seeds).") in md
    # a variant that meets the target nowhere its base does not is no headline candidate: no such line
    assert md.count("Against the best peer") == 1


def test_a_variant_built_on_another_is_compared_with_that_one():
    rows = [_mt_row("discrete:x0", 1, 10, 10, ""), _mt_row("discrete:x0_s1twothirds", 1, 30, 30, ""),
            _mt_row("discrete:x0_s1twothirds_flat", 1, 40, 40, "")]
    md = variant_table(success_tables(rows)[1])
    assert "`discrete:x0_s1twothirds_flat` against `discrete:x0_s1twothirds`" in md
    assert "| S | `reach-v3,push-v3` | 10 | 30.0 (1) | 40.0 (1) | +10.0 |" in md
    assert "`discrete:x0_s1twothirds` against `discrete:x0`" in md


def test_scaling_table_ignores_a_larger_set_that_nests_nothing():
    nested = [_mt_row(OURS, 1, 60, 40, ""),
              {**_mt_row(OURS, 1, 60, 40, ""), "tasks": "reach-v3", "per_task_success": {"reach-v3": 70},
               "mean_success": 70.0}]
    group = {**_mt_row(OURS, 1, 60, 40, ""), "tasks": "medium", "mean_success": 30.0,
             "per_task_success": {t: 30.0 for t in ("basketball-v3", "bin-picking-v3", "box-close-v3")}}
    md = scaling_table(nested + [group], success_tables(nested + [group])[1])
    assert "| policy | 1 tasks | 2 tasks |" in md and "3 tasks" not in md
    assert "Not measured yet" in scaling_table([group], success_tables([group])[1])



def test_before_after_chains_each_setups_older_commits_oldest_first():
    from benchmark_report import before_after_table

    row = {"setup": "discrete (paper size)", "chunk_p50_ms": 300.0, "per_action_ms": 20.0, "date": "2026-12-15 05:45 UTC",
           "command": "PYTHONPATH=/tmp/old python examples/benchmark_speed.py --only discrete",
           "inference_breakdown_ms": {"observation encoder": 90.0, "DDIM denoising": 200.0}}
    middle = {**row, "commit": "bbb", "date": "2026-12-16 11:00 UTC", "chunk_p50_ms": 250.0, "command": "PYTHONPATH=/tmp/b x",
              "inference_breakdown_ms": {"observation encoder": 90.0, "DDIM denoising": 150.0}}
    before = [middle, {**row, "commit": "aaa"}, {**row, "setup": "act (default)", "commit": "aaa"}]
    after = [{**row, "commit": "ccc", "date": "2026-12-16 11:10 UTC", "chunk_p50_ms": 200.0,
              "inference_breakdown_ms": {"observation encoder": 90.0, "DDIM denoising": 100.0}}]
    md = before_after_table(before, after)
    lines = md.splitlines()
    first = lines.index("| discrete (paper size) | `aaa` | 2026-12-15 05:45 UTC | 300 | 20.0 | 90 | 200 |")
    assert lines[first + 1] == "| discrete (paper size) | `bbb` | 2026-12-16 11:00 UTC | 250 | 20.0 | 90 | 150 |"
    assert lines[first + 2] == "| discrete (paper size) | `ccc` | 2026-12-16 11:10 UTC | 200 | 20.0 | 90 | 100 |"
    # aaa and bbb ran on different days (machine sessions): no change is computed between them
    assert "`aaa` -> `bbb`" not in md
    assert ("`bbb` -> `ccc` (2026-12-16 11:00 UTC -> 2026-12-16 11:10 UTC): observation encoder 90 -> 90 ms (+0 %), "
            "DDIM denoising 150 -> 100 ms (-33 %), chunk 250 -> 200 ms.") in md
    assert "act (default)" not in md and "PYTHONPATH=/tmp/old" in md and "PYTHONPATH=/tmp/b x" in md
    assert before_after_table(before, []) == ""


def test_profile_table_lists_the_top_operators_of_each_profiled_call():
    row = {"setup": "discrete (paper size)", "date": "2026-12-15 07:00 UTC", "commit": "abc1234", "load_avg_1min": 1.5,
           "command": "python examples/benchmark_speed.py --profile", "profile_top_operators": {
               "DDIM denoising": [{"op": "aten::_slow_conv2d_forward", "share": 0.65, "calls": 330},
                                  {"op": "aten::mm", "share": 0.065, "calls": 120}],
               "training step, stage 1": [{"op": "aten::convolution_backward", "share": 0.32, "calls": 22}]}}
    md = profile_table([row, {"setup": "act (default)"}])
    assert ("| discrete (paper size) | `abc1234` | DDIM denoising | `aten::_slow_conv2d_forward` 65 % (330), "
            "`aten::mm` 6 % (120) |") in md
    assert "| discrete (paper size) | `abc1234` | training step, stage 1 | `aten::convolution_backward` 32 % (22) |" in md
    assert "act (default)" not in md and "at `abc1234` (1-min load average 1.5" in md
    later = {**row, "date": "2026-12-16 11:00 UTC", "commit": "def5678", "command": "python x --profile",
             "profile_top_operators": {"DDIM denoising": [{"op": "aten::addmm", "share": 0.7, "calls": 160}]}}
    lines = profile_table([later, row]).splitlines()
    old = lines.index("| discrete (paper size) | `abc1234` | training step, stage 1 | `aten::convolution_backward` 32 % (22) |")
    assert lines[old + 1] == "| discrete (paper size) | `def5678` | DDIM denoising | `aten::addmm` 70 % (160) |"
    assert any(line.startswith("Measured 2026-12-16 11:00 UTC at `def5678`") and "`python x --profile`" in line
               for line in lines)
    assert profile_table([{"setup": "act (default)"}]) == ""


def test_a_peer_note_says_what_the_peer_was_given_on_its_tier():
    tier_s = _row("multi_task_dit", 1, 50.0, 0.0)
    tier_v = {**_row("multi_task_dit", 1, 20.0, 0.0), "tier": "V"}
    md, _ = success_tables([tier_s, tier_v])
    s_table, v_table = md.split("### Tier V")
    assert "full 39-D state as observation.state" in s_table and "small CLIP" not in s_table
    assert "small CLIP for text and images" in v_table and "39-D" not in v_table


def test_speed_floors_are_derived_from_the_measured_row():
    ours = {"setup": "discrete (paper size)", "n_action_steps": 16, "per_action_ms": 10.0, "memory_read_GBps": 25.0,
            "denoiser_params_M": 100.0, "denoiser_once_per_chunk_params_M": 40.0, "ddim_steps": 10,
            "inference_breakdown_ms": {"text encoder (cached)": 0.0, "observation encoder": 80.0,
                                       "DDIM denoising": 170.0, "snap to codes": 0.0, "VQ-VAE decoder": 20.0}}
    ddpm, act = {"per_action_ms": 1000.0}, {"per_action_ms": 2.0}
    md = "\n".join(speed_floors(ours, ddpm, act))
    # (60 M x 10 steps + 40 M once) x 4 B = 2.56 GB; at 25 GB/s 102 ms.
    assert "60.0 M float32 weights at each of 10 steps plus 40.0 M once per chunk" in md
    assert "= 2.56 GB per chunk" in md and "takes at least 102 ms; measured 170 ms" in md
    int8 = {**ours, "setup": "discrete (paper size + int8_inference)", "denoiser_int8_params_M": 50.0,
            "inference_breakdown_ms": {**ours["inference_breakdown_ms"], "DDIM denoising": 60.0}}
    md_int8 = "\n".join(speed_floors(ours, ddpm, act, [int8]))
    # ((10 M x 4 B + 50 M x 1 B) x 10 steps + 40 M x 4 B) = 1.06 GB; at 25 GB/s 42 ms.
    assert ("`discrete (paper size + int8_inference)`: DDIM at batch 1 reads the denoiser's weights from memory: "
            "60.0 M weights (50.0 M of them int8, the rest float32) at each of 10 steps") in md_int8
    assert "= 1.06 GB per chunk" in md_int8 and "takes at least 42 ms; measured 60 ms" in md_int8
    # 1000 ms / 100 x 16 actions = 160 ms; 3 x 2 ms x 16 = 96 ms; encoder + decoder = 100 ms.
    assert "at most 160 ms and 3x ACT at most 96 ms" in md and "takes 100 ms of the paper-size chunk" in md
    older = {k: v for k, v in ours.items() if k != "denoiser_once_per_chunk_params_M"}
    assert "GB per chunk" not in "\n".join(speed_floors(older, ddpm, act))  # rows of older runs: no floor line


def test_skill_composition_compares_with_the_row_of_the_run_that_held_the_checkpoint(tmp_path):
    def mt10(steps, date, drawer):
        return {**_row("discrete:x0", 1, 0, 0), "tasks": "mt10", "steps": steps, "date": date,
                "per_task_success": {"drawer-open-v3": drawer}}

    # The same set, name and seed at 2000 steps, then 4000 (which, in the layout before the budget was part of the
    # run folder, reused its folder); a 3000-step run in the new layout.
    rows = [mt10(2000, "2026-12-14 12:00 UTC", 90.0), mt10(4000, "2026-12-15 17:00 UTC", 50.0),
            mt10(3000, "2026-12-15 18:00 UTC", 20.0)]
    composition = tmp_path / "composition.json"
    for checkpoint, date, own in (
            ("outputs/bench/tier_s/mt10/discrete:x0/seed1/train/checkpoints/last", "2026-12-14 17:29 UTC", "90 %"),
            ("outputs/bench/tier_s/mt10/discrete:x0/seed1/train/checkpoints/last", "2026-12-15 17:30 UTC", "50 %"),
            ("outputs/bench/tier_s/mt10/discrete:x0/3000steps/seed1/train/checkpoints/last", "2026-12-16 00:00 UTC",
             "20 %")):
        composition.write_text(json.dumps({"instruction": "i", "checkpoint": checkpoint, "date": date,
                                           "success": {"drawer-open-v3": 70.0}}))
        assert f"| drawer-open-v3 | 70 % | {own} |" in composition_table(composition, rows)
    # The 3000-step folder trained again after its row was recorded: that row scored other weights.
    retrained = "outputs/bench/tier_s/mt10/discrete:x0/3000steps/seed1/train/checkpoints/last"
    composition.write_text(json.dumps({"instruction": "i", "checkpoint": retrained, "date": "2026-12-17 00:00 UTC",
                                       "checkpoint_written": "2026-12-16 12:00 UTC",
                                       "success": {"drawer-open-v3": 70.0}}))
    assert "| drawer-open-v3 | 70 % | n/a |" in composition_table(composition, rows)


def _horizon_line(policy, seed, flags, mean, tasks="hard"):
    """A row of examples/benchmark_inference.py: one seed's checkpoint evaluated at other inference `flags`."""
    return {"tier": "S", "tasks": tasks, "steps": 10, "policy": policy, "seed": seed, "setting": "s",
            "flags": flags, "mean_success": mean, "recorded_mean_success": 0.0}


def test_horizon_table_holds_ours_against_the_peers_at_each_number_of_actions_run_per_prediction():
    def line(policy, seed, flags, mean):
        return _horizon_line(policy, seed, flags, mean, tasks="reach-v3,push-v3")
    recorded = [{**_row(p, seed, m, m), "train_cmd": "lerobot-train --policy.n_action_steps=8"}
                for p, seed, m in ((OURS, 1, 80), (OURS, 2, 90), ("act", 1, 70), ("act", 2, 70), (OURS, 3, 0))]
    ens = "--policy.n_action_steps=1 --policy.temporal_ensemble_coeff=0.01"
    rows = [line(OURS, 1, "--policy.n_action_steps=4", 84), line(OURS, 2, "--policy.n_action_steps=4", 86),
            line("act", 1, "--policy.n_action_steps=4", 90), line("act", 2, "--policy.n_action_steps=4", 80),
            line("act", 1, ens, 60),
            line(OURS, 3, "--policy.n_action_steps=4 --policy.num_inference_steps=5", 0)]  # not a horizon alone
    md = horizon_table(rows, recorded)
    assert f"| actions run per prediction | `{OURS}` | `act` | `{OURS}` minus best peer |" in md
    assert "| 1 + ACT's temporal ensembling (coeff 0.01) |  | 60.0 (1 seed) |  |" in md
    assert "| 4 | 85.0 (2 seeds) | 85.0 (2 seeds) | +0.0 |" in md
    # the trained horizon is the success rows of the seeds measured at other horizons (seed 3 was not: only at
    # another setting, which does not enter the table)
    assert "| 8 | 85.0 (2 seeds) | 70.0 (2 seeds) | +15.0 |" in md
    assert "Not measured yet" in horizon_table([], recorded)
    assert "ran at no other horizon" not in md
    # a better peer with no horizon rows: the last column is said to be against the peers shown only
    better = [{**_row("act:lr3e4", seed, 95, 95), "train_cmd": "lerobot-train --policy.n_action_steps=8"} for seed in (1, 2)]
    assert ("The best peer of this set's success table, `act:lr3e4` (95.0, 2 seeds), ran at no other horizon: the last "
            "column is against the peers shown only.") in horizon_table(rows, recorded + better)

    # DART checkpoints of the same seeds: their own table, against their own success rows, never mixed in
    dart = {"expert_noise": 0.2}
    dart_recorded = [{**r, **dart, "mean_success": r["mean_success"] - 10} for r in recorded]
    both = rows + [{**line(OURS, 1, "--policy.n_action_steps=4", 50), **dart},
                   {**line("act", 1, "--policy.n_action_steps=4", 40), **dart}]
    md = horizon_table(both, recorded + dart_recorded)
    plain, _, noisy = md.partition("DART demos (expert noise 0.2)")
    assert "| 4 | 85.0 (2 seeds) | 85.0 (2 seeds) | +0.0 |" in plain
    assert "| 4 | 50.0 (1 seed) | 40.0 (1 seed) | +10.0 |" in noisy
    assert "| 8 | 70.0 (1 seed) | 60.0 (1 seed) | +10.0 |" in noisy


def _horizon_recorded(*policy_means):
    return [{**_row(p, 1, m, m), "tasks": "hard", "train_cmd": "lerobot-train --policy.n_action_steps=8"}
            for p, m in policy_means]


def test_horizon_table_shows_the_training_an_inference_only_headline_shares_and_no_other_base(monkeypatch):
    inference_only, trained_as = next(iter(INFERENCE_ONLY_OF.items()))  # changes only inference flags
    monkeypatch.setitem(HEADLINE, "S", inference_only)
    monkeypatch.setattr(benchmark_report, "EARLIER_HEADLINES", {})
    recorded = _horizon_recorded((trained_as, 80), ("act", 70))
    rows = [_horizon_line(trained_as, 1, "--policy.n_action_steps=4", 90),
            _horizon_line("act", 1, "--policy.n_action_steps=4", 60)]
    md = horizon_table(rows, recorded)
    assert f"| actions run per prediction | `{trained_as}` | `act` | `{trained_as}` minus best peer |" in md
    assert "| 4 | 90.0 (1 seed) | 60.0 (1 seed) | +30.0 |" in md
    # Tier V's headline trains differently from its base, so the base's horizons are not shown for it
    ours_v = HEADLINE["V"]
    assert ours_v not in INFERENCE_ONLY_OF
    base_v = VARIANT_BASES[ours_v]
    v_rows = [{**r, "tier": "V", "policy": base_v if r["policy"] == trained_as else r["policy"]} for r in rows]
    v_recorded = [{**r, "tier": "V", "policy": base_v if r["policy"] == trained_as else r["policy"]}
                  for r in recorded]
    assert "Not measured yet" in horizon_table(v_rows, v_recorded)


def test_horizon_table_falls_back_to_an_earlier_headline_by_name_and_prefers_the_present_one(monkeypatch):
    monkeypatch.setitem(HEADLINE, "S", "discrete:new")
    monkeypatch.setattr(benchmark_report, "EARLIER_HEADLINES", {"S": ("discrete:old",)})
    recorded = _horizon_recorded(("discrete:old", 80), ("discrete:new", 85), ("act", 70))
    rows = [_horizon_line("discrete:old", 1, "--policy.n_action_steps=4", 90),
            _horizon_line("act", 1, "--policy.n_action_steps=4", 60)]
    md = horizon_table(rows, recorded)
    assert "| actions run per prediction | `discrete:old` | `act` | `discrete:old` minus best peer |" in md
    assert "| 4 | 90.0 (1 seed) | 60.0 (1 seed) | +30.0 |" in md
    md = horizon_table(rows + [_horizon_line("discrete:new", 1, "--policy.n_action_steps=4", 75)], recorded)
    assert "| actions run per prediction | `discrete:new` | `act` | `discrete:new` minus best peer |" in md
    assert "| 4 | 75.0 (1 seed) | 60.0 (1 seed) | +15.0 |" in md
    monkeypatch.setattr(benchmark_report, "EARLIER_HEADLINES", {})  # no earlier headline: nothing of ours to show
    assert "Not measured yet" in horizon_table(rows, recorded)


def _diagnosed_run(tasks: str, steps: int, seed: int, task: str, date: str) -> tuple[list[dict], str]:
    """A success row of ours whose lerobot-eval ran 2 episodes per task from env seed 1000 (`task` at 50 %), in a
    list as the diagnostic tables take it, and the path of its checkpoint."""
    success = [{**_row(OURS, seed, 0, 0), "tasks": tasks, "steps": steps, "date": date,
                "per_task_success": {task: 50.0}, "eval_cmd": "lerobot-eval --seed=1000", "eval_episodes_per_task": 2}]
    return success, f"outputs/bench/tier_s/{tasks}/{OURS}/{steps}steps/seed{seed}/train/checkpoints/last/pretrained_model"


def test_assembly_failure_table_counts_the_stages_and_checks_the_rollout_against_lerobot_eval():
    success, path = _diagnosed_run("hard", 4000, 1, "assembly-v3", "2026-12-21 20:00 UTC")

    def episode(stage, radius, dx):
        return {"stage": stage, "min_radius_cm": radius, "offset_xy_cm": [dx, -1.0], "demo_peg_distance_cm": 1.0}
    row = {"policy_path": path, "seed": 1000, "n_episodes": 2, "date": "2026-12-21 21:00 UTC", "command": "c",
           "stages": {"success": 1, "not_aligned": 1},
           "episodes": [episode("success", 1.0, 1.0), episode("not_aligned", 2.5, 3.0)]}
    md = assembly_failure_table([row, {**row, "seed": 0}], success)
    assert (f"| Tier S `hard` 4000 steps `{OURS}` | 1 | 1000-1001 | 1 | 0 | 1 | 0 | 1.0 / 2.5 | +2.0, -1.0 "
            "| n/a | n/a | 1.0 / 1.0 | 50 |") in md  # a row from before the grasp and hand were recorded
    # other env seeds: no lerobot-eval %
    assert "| 1 | 0-1 | 1 | 0 | 1 | 0 |" in md and md.count("| 1.0 / 1.0 | n/a |") == 1
    # A re-run of the same checkpoint and episodes that records the grasp and hand replaces the older row; the
    # grasp's share is the demos' grasp minus the episodes' (a hand 1 cm further back moves the nut 1 cm on).
    rerun = {**row, "date": "2026-12-24 19:00 UTC", "demo_grasp_offset_cm": [-1.0, 0.0],
             "demo_hand_offset_xy_cm": [12.0, 0.0],
             "episodes": [{**e, "grasp_offset_cm": [g, 0.0], "hand_offset_xy_cm": [h, -1.0]}
                          for e, g, h in zip(row["episodes"], (-1.0, -2.0), (12.0, 14.0))]}
    md = assembly_failure_table([row, rerun], success)
    assert "| 1.0 / 2.5 | +2.0, -1.0 | +0.5, -0.0 | +1.0, -1.0 | 1.0 / 1.0 | 50 |" in md and md.count("1000-1001") == 1
    # the same episodes under an inference setting: a row of its own, named, not held against the success row
    ensembled = {**rerun, "policy_settings": {"n_action_steps": 1, "temporal_ensemble_coeff": 0.01}}
    md = assembly_failure_table([rerun, ensembled], success)
    assert md.count("1000-1001") == 2
    assert (f"`{OURS}`, run with `--policy.n_action_steps=1 --policy.temporal_ensemble_coeff=0.01` | 1 | 1000-1001 |"
            in md) and "| 1.0 / 1.0 | n/a |" in md
    retrained = {**row, "checkpoint_written": "2026-12-21 20:30 UTC"}  # after its run's success row
    assert f"| `{path}` |  | 1000-1001 |" in assembly_failure_table([retrained], success)  # no run: no seed, no %
    assert "Tier S `hard`" in assembly_failure_table([{**row, "checkpoint_written": "2026-12-21 19:00 UTC"}], success)
    assert "Not measured yet" in assembly_failure_table([], success)


def test_reach_failure_table_lists_the_failures_closest_approach_and_checks_the_rollout_against_lerobot_eval():
    success, path = _diagnosed_run("mt10", 2000, 4, "reach-v3", "2026-12-24 10:00 UTC")

    def episode(success, closest, dz):
        return {"success": success, "closest_cm": closest, "offset_cm": [1.0, -2.0, dz]}
    row = {"policy_path": path, "seed": 1000, "n_episodes": 2, "date": "2026-12-24 11:00 UTC", "command": "c",
           "hand_above_tcp_cm": 4.5, "episodes": [episode(True, 4.9, -1.0), episode(False, 7.5, -5.0)]}
    md = reach_failure_table([row, {**row, "seed": 0}], success)
    assert "4.5 cm above the tool centre" in md and "leaves 2.2 cm of tolerance" in md  # sqrt(5^2 - 4.5^2)
    assert f"| Tier S `mt10` 2000 steps `{OURS}` | 4 | 1000-1001 | 1 / 2 | 7.5 | +1.0, -2.0, -5.0 | 50 |" in md
    assert "| 4 | 0-1 | 1 / 2 | 7.5 |" in md and md.count("| n/a |") == 1  # other env seeds: no lerobot-eval row
    solved = {**row, "episodes": [episode(True, 4.9, -1.0)] * 2}
    assert "| 2 / 2 | - | - | 50 |" in reach_failure_table([solved], success)
    assert "Not measured yet" in reach_failure_table([], success)


def test_grasp_failure_table_counts_the_stages_with_each_outcomes_grasp():
    success, path = _diagnosed_run("assembly-v3,hand-insert-v3,pick-out-of-hole-v3", 2000, 7, "pick-out-of-hole-v3",
                                   "2026-12-25 04:00 UTC")
    path = path.replace(",", "+")  # run_layout's folder for a task list

    def episode(stage, opening, closest, lift, closing=None, effort=None):
        return {"success": stage == "success", "stage": stage, "min_opening": opening, "closest_cm": closest,
                "lift_cm": lift, "closing_cm": closing, "closing_step": closing and 70 + 10 * closing,
                "grip_step": effort and 21, "grip_effort": effort, "reached_step": closing and 33,
                "waiting_dz_cm": closing and -closing}
    row = {"policy_path": path, "task": "pick-out-of-hole-v3", "seed": 1000, "n_episodes": 2,
           "date": "2026-12-25 05:00 UTC", "command": "c",
           "episodes": [episode("success", 0.48, 0.3, 20.0, 0.5, 0.1), episode("not_lifted", 0.3, 0.5, 1.0, 6.0, 0.9)]}
    md = grasp_failure_table([row], success)
    assert (f"| Tier S `assembly-v3,hand-insert-v3,pick-out-of-hole-v3` 2000 steps `{OURS}` | 7 "
            "| `pick-out-of-hole-v3` | 1000-1001 | 1 | 0 | 1 | 0 | 0.48 / 0.30 | 0.3 / 0.5 | 0.5 / 6.0 | 75 / 130 "
            "| 21 / 21 | 0.10 / 0.90 | 33 / 33 | -0.5 / -6.0 | 20.0 / 1.0 | 50 |") in md
    # fingers that never closed, nor gripped: no closing distance or step, no grip step or effort
    missed = {**row, "episodes": [episode("not_reached", 1.0, 6.0, 0.0)] * 2}
    assert "| 0 | 2 | 0 | 0 | - / 1.00 | - / 6.0 | - / - | - / - | - / - | - / - | - / - | - / - | - / 0.0 | 50 |" in (
        grasp_failure_table([missed], success))
    older = {**row, "episodes": [{k: v for k, v in e.items() if k != "grip_effort"} for e in row["episodes"]]}
    assert "| 21 / 21 | n/a | 33 / 33 |" in grasp_failure_table([older], success)  # recorded before the field
    assert "Not measured yet" in grasp_failure_table([], success)


def test_demos_table_holds_each_policy_against_its_plain_demo_runs_of_the_same_seeds():
    plain = [_row(OURS, 1, 50, 70), _row(OURS, 2, 70, 90), _row("act:lr3e4", 1, 60, 60), _row("act:lr3e4", 2, 80, 80),
             _row("act:lr3e4", 3, 0, 0)]  # seed 3 was not run on DART demos: not averaged in
    dart = [{**_row(OURS, 1, 90, 90), "expert_noise": 0.2}, {**_row(OURS, 2, 70, 90), "expert_noise": 0.2},
            {**_row("act:lr3e4", 1, 60, 80), "expert_noise": 0.2},
            {**_row("act:lr3e4", 2, 60, 80), "expert_noise": 0.2},
            {**_row("diffusion", 1, 10, 10), "expert_noise": 0.2}]  # no plain row of its seed: n/a, not a mean
    md = demos_table(dart, plain, "--expert_noise 0.2", "DART")
    assert "expert noise 0.2" in md
    assert f"| `{OURS}` | DART | 80 | 90 | **85.0** | 7.1 | 1,2 |" in md
    assert f"| `{OURS}` | plain | 60 | 80 | **70.0** | 14.1 | 1,2 |" in md
    assert "| `act:lr3e4` | plain | 70 | 70 | **70.0** | 14.1 | 1,2 |" in md
    assert "| `diffusion` | plain | n/a | n/a | n/a | n/a | n/a | n/a | n/a |" in md
    assert f"- DART demos: `{OURS}` minus `act:lr3e4` **+15.0** points (on 2 seeds, fewer than the protocol's 3)." in md
    assert f"- plain demos: `{OURS}` minus `act:lr3e4` **+0.0** points (on 2 seeds" in md
    assert "Not measured yet: `python examples/benchmark_success.py ... --expert_noise 0.2`" in demos_table(
        [], plain, "--expert_noise 0.2", "DART")
    past = [{**_row(OURS, 1, 100, 70), "post_success_steps": 16}, {**_row("act:lr3e4", 1, 40, 60), "post_success_steps": 16}]
    md = demos_table(past, plain, "--post_success_steps 16", "past success")
    assert "demos run 16 steps past success; plain:" in md
    assert f"| `{OURS}` | past success | 100 | 70 | **85.0** | n/a (1 seed) | 1 |" in md
    assert f"- past success demos: `{OURS}` minus `act:lr3e4` **+35.0** points (on 1 seed" in md
    assert f"- plain demos: `{OURS}` minus `act:lr3e4` **+0.0** points (on 1 seed" in md


def test_error_table_puts_each_tasks_errors_beside_the_success_of_the_same_runs():
    success = [{**_row("discrete:x0", seed, a, b), "date": "2026-12-15 10:00 UTC"}
               for seed, a, b in ((1, 80, 0), (2, 60, 10))]

    def measured(seed, recon_reach, recon_push):
        return {"checkpoint": f"outputs/bench/tier_s/reach-v3+push-v3/discrete:x0/10steps/seed{seed}/train/x",
                "date": "2026-12-15 11:00 UTC", "command": f"python examples/error_per_task.py {seed}",
                "per_task": {t: {"frames": 5, "recon_l1": r, "policy_l1": 2 * r, "code_agreement": 0.5,
                                 "recon_l1_per_dim": [r, r, r, 0.0]}
                             for t, r in (("reach-v3", recon_reach), ("push-v3", recon_push))}}

    stage1_only = {**measured(3, 0.05, 0.07), "checkpoint": "outputs/probe/checkpoints/000666/pretrained_model",
                   "optim_step": 666, "vqvae_steps_done": 666}
    md = error_table([measured(1, 0.1, 0.3), measured(2, 0.2, 0.5), stage1_only], success)
    assert "stage-1 L1 per dim (0, 1, 2, 3: unnamed in the dataset) |" in md  # rows of datasets that named none
    named = {**measured(1, 0.1, 0.3), "action_names": ["x", "y", "z", "gripper"]}
    for t, change in (("reach-v3", [0.01, 0.02, 0.03, 0.0]), ("push-v3", [0.1, 0.1, 0.4, 0.0])):
        named["per_task"][t]["demo_step_change_per_dim"] = change
    md_named = error_table([named], success)
    assert "stage-1 L1 per dim (x, y, z, gripper) |" in md_named
    assert "| push-v3 | 0 | 0.300 | 0.30, 0.30, 0.30, 0.00 | 0.600 | 50 % | 0.100, 0.100, 0.400, 0.000 |" in md_named
    # a checkpoint no success row holds is listed with its reconstruction alone, not averaged into the runs
    assert ("| `outputs/probe/checkpoints/000666/pretrained_model` | 666 (666) | 0.070 (0.07, 0.07, 0.07, 0.00) | "
            "0.050 (0.05, 0.05, 0.05, 0.00) |") in md
    assert "Tier S `reach-v3,push-v3`, 10 steps, `discrete:x0`, seeds 1,2:" in md
    lines = [line for line in md.splitlines() if line.startswith("| push-v3") or line.startswith("| reach-v3")]
    assert lines == ["| push-v3 | 5 | 0.400 | 0.40, 0.40, 0.40, 0.00 | 0.800 | 50 % | n/a (not recorded) |",  # worst first
                     "| reach-v3 | 70 | 0.150 | 0.15, 0.15, 0.15, 0.00 | 0.300 | 50 % | n/a (not recorded) |"]
    assert "rank correlation" not in md  # two cells are too few to rank
    assert "Not measured yet" in error_table([], success)
    # a run on DART demonstrations of the same policy, set, budget and seed is its own table, not averaged in
    dart_run = {**success[0], "expert_noise": 0.2, "per_task_success": {"reach-v3": 100, "push-v3": 40}}
    dart = {**measured(1, 0.9, 0.9), "checkpoint": "outputs/bench/tier_s/reach-v3+push-v3_expertnoise0.2/"
            "discrete:x0/10steps/seed1/train/x"}
    md = error_table([measured(1, 0.1, 0.3), dart], [*success, dart_run])
    assert "Tier S `reach-v3,push-v3`, 10 steps, `discrete:x0`, seeds 1:" in md
    assert "Tier S `reach-v3,push-v3`, 10 steps, DART demos (expert noise 0.2), `discrete:x0`, seeds 1:" in md
    assert "| push-v3 | 0 | 0.300 |" in md and "| push-v3 | 40 | 0.900 |" in md
    # seed 2's folder trained again after its row was recorded: its weights are not that row's, so not paired
    retrained = {**measured(2, 0.9, 0.9), "checkpoint_written": "2026-12-16 09:00 UTC"}
    md = error_table([measured(1, 0.1, 0.3), retrained], success)
    assert "Tier S `reach-v3,push-v3`, 10 steps, `discrete:x0`, seeds 1:" in md
    assert "| `outputs/bench/tier_s/reach-v3+push-v3/discrete:x0/10steps/seed2/train/x` | ? (?) |" in md
    kept = {**measured(2, 0.2, 0.5), "checkpoint_written": "2026-12-15 09:30 UTC"}  # written before its row
    assert "seeds 1,2:" in error_table([measured(1, 0.1, 0.3), kept], success)


def test_decoder_reliance_table_shows_what_swapping_observation_or_codes_costs_per_task():
    success = [{**_row("discrete:x0", seed, a, b), "date": "2026-12-15 10:00 UTC"}
               for seed, a, b in ((1, 80, 0), (2, 60, 10))]

    def measured(seed, other_codes):
        return {"checkpoint": f"outputs/bench/tier_s/reach-v3+push-v3/discrete:x0/10steps/seed{seed}/train/x",
                "date": "2026-12-15 11:00 UTC", "command": "python examples/error_per_task.py",
                "per_task": {t: {"frames": 5, "recon_l1": 0.1, "recon_l1_other_frame": 0.15,
                                 "recon_l1_other_codes": other_codes * k, "policy_l1": 0.2, "code_agreement": 0.5,
                                 "recon_l1_per_dim": [0.1] * 4} for t, k in (("reach-v3", 1), ("push-v3", 2))}}

    older = measured(1, 0.5)
    for m in older["per_task"].values():  # a row recorded before the swaps existed is left out
        del m["recon_l1_other_frame"], m["recon_l1_other_codes"]
    md = decoder_reliance_table([measured(1, 0.5), measured(2, 0.7), older], success)
    assert "Tier S `reach-v3,push-v3`, 10 steps, `discrete:x0`, seeds 1,2:" in md
    assert "| reach-v3 | 70 | 0.100 | 0.150 | 0.600 | 1.5x | 6.0x |" in md
    assert "| push-v3 | 5 | 0.100 | 0.150 | 1.200 | 1.5x | 12.0x |" in md
    assert "the observation swap multiplies the L1 by **1.5x**, the codes swap by **9.0x**." in md
    retrained = {**measured(2, 0.7), "checkpoint_written": "2026-12-16 09:00 UTC"}  # after seed 2's row
    md = decoder_reliance_table([measured(1, 0.5), retrained], success)
    assert "seeds 1:" in md and "| reach-v3 | 80 | 0.100 | 0.150 | 0.500 | 1.5x | 5.0x |" in md
    assert ("`outputs/bench/tier_s/reach-v3+push-v3/discrete:x0/10steps/seed2/train/x`, no success row of these "
            "weights") in md
    assert "| reach-v3 | n/a | 0.100 | 0.150 | 0.700 | 1.5x | 7.0x |" in md
    assert "Not measured yet" in decoder_reliance_table([older], success)


def test_goal_marker_table_puts_the_markers_pixels_beside_the_best_peers_and_the_headlines_tier_v_success():
    def px(c2, c3):
        return {"corner2": {"mean": c2, "min": 0, "max": 3}, "corner3": {"mean": c3, "min": 0, "max": 3}}

    measured = [{"task": t, "image_size": n, "seeds": 10, "pixels": p, "date": "d",
                 "cmd": "python examples/goal_pixels.py"}
                for t, n, p in (("reach-v3", 48, px(1.6, 1.4)), ("reach-v3", 96, px(6.4, 5.0)),
                                ("push-v3", 48, None), ("push-v3", 96, None))]
    tier_v = [{**_row(policy, seed, a, b), "tier": "V"} for policy, seed, a, b in
              (("act", 1, 40, 100), ("act", 2, 20, 100), ("diffusion", 1, 90, 0), (HEADLINE["V"], 1, 10, 80),
               ("discrete:x0", 1, 100, 100))]  # ours is the headline's, not a variant with a higher mean
    md = goal_marker_table(measured, [*tier_v, _row("act", 1, 100, 100)])  # the Tier S row is not Tier V's
    assert ("| task | goal px at 48x48 (corner2 / corner3) | goal px at 96x96 (corner2 / corner3) | "
            f"Tier V success % `act` (10 steps) | Tier V success % `{HEADLINE['V']}` (10 steps) |") in md
    assert "| reach-v3 | 1.6 / 1.4 | 6.4 / 5.0 | 30 | 10 |" in md  # act beats diffusion on the mean (65 vs 45)
    assert "| push-v3 | no goal site | no goal site | 100 | 80 |" in md
    assert "Not measured yet" in goal_marker_table([], tier_v)


def test_headline_table_holds_each_tiers_headline_against_the_best_peer_on_each_set_and_budget():
    from benchmark_report import headline_table

    ours_v = HEADLINE["V"]
    rows = [_mt_row(OURS, 1, 80, 60, ""), _mt_row(OURS, 2, 84, 64, ""), _mt_row("act", 1, 50, 50, ""),
            _mt_row("diffusion", 1, 60, 60, ""), _mt_row("discrete:x0", 1, 99, 99, ""),
            {**_mt_row(OURS, 1, 60, 60, ""), "steps": 20}, {**_mt_row("act", 1, 55, 55, ""), "steps": 20},
            {**_mt_row("diffusion", 1, 10, 10, ""), "steps": 30},  # no headline row at 30 steps: left out
            {**_mt_row(ours_v, 1, 40, 40, ""), "tier": "V"}, {**_mt_row("act", 1, 35, 35, ""), "tier": "V"},
            {**_mt_row(OURS, 1, 90, 90, ""), "tier": "V"}]  # Tier S's headline is not Tier V's
    md, verdict = headline_table(success_tables(rows)[1])
    assert f"| S | `reach-v3,push-v3` | 10 | `{OURS}` | 72.0 (2) | `diffusion` 60.0 (1) | **+12.0** |  | met |" in md
    assert f"| S | `reach-v3,push-v3` | 20 | `{OURS}` | 60.0 (1) | `act` 55.0 (1) | **+5.0** |  | missed |" in md
    assert f"| V | `reach-v3,push-v3` | 10 | `{ours_v}` | 40.0 (1) | `act` 35.0 (1) | **+5.0** |  | missed |" in md
    assert "| 30 |" not in md and "discrete:x0 " not in md and "90.0" not in md  # another of ours is not a peer
    assert verdict == (f"Ours (Tier S `{OURS}`, Tier V `{ours_v}`) meets the +10-point target over the best peer on "
                       "1 of 3 (tier, set, budget) pairs; missed on: Tier S `reach-v3,push-v3` at 20 steps (+5.0 "
                       "against `act`), Tier V `reach-v3,push-v3` at 10 steps (+5.0 against `act`). Not run for ours beside a peer's run: Tier S "
                       "`reach-v3,push-v3` at 30 steps.")


def test_ab_table_gives_each_setup_against_the_first_of_its_run():
    row = {"ab": ["discrete (paper size)", "discrete (paper size + int8_inference)"], "chunks_timed": 30,
           "torch_threads": 2, "chunk_p50_ms": {"discrete (paper size)": 240.0,
                                                "discrete (paper size + int8_inference)": 180.0},
           "machine": "m", "date": "d", "commit": "c", "command": "python examples/benchmark_speed.py --ab x"}
    md = ab_table([row])
    assert "| discrete (paper size) | 30 | 240 | +0 % |  |  |" in md  # recorded before n_action_steps was
    assert "| discrete (paper size + int8_inference) | 30 | 180 | -25 % |  |  |" in md
    assert "`python examples/benchmark_speed.py --ab x`" in md and ab_table([]) == ""
    peers = {**row, "ab": ["discrete (paper size)", "diffusion (default, DDPM-100)"],
             "chunk_p50_ms": {"discrete (paper size)": 240.0, "diffusion (default, DDPM-100)": 16000.0},
             "n_action_steps": {"discrete (paper size)": 16, "diffusion (default, DDPM-100)": 8}}
    md = ab_table([peers])
    assert "| discrete (paper size) | 30 | 240 | +0 % | 15.0 |  |" in md
    assert "| diffusion (default, DDPM-100) | 30 | 16000 | +6567 % | 2000.0 | 133.3x slower |" in md
    act = {**peers, "ab": ["discrete (paper size)", "act (default)"],
           "chunk_p50_ms": {"discrete (paper size)": 240.0, "act (default)": 80.0},
           "n_action_steps": {"discrete (paper size)": 16, "act (default)": 100}}
    assert "| act (default) | 30 | 80 | -67 % | 0.8 | 18.8x faster |" in ab_table([act])


def test_a_peers_variant_counts_as_a_peer_and_the_sets_it_was_not_run_on_are_listed_as_gaps():
    from benchmark_report import headline_table

    rows = [_row(OURS, 1, 80, 60), _row("act", 1, 50, 30), _row("act:lr1e4", 1, 90, 70),
            {**_row("act", 1, 20, 20), "steps": 20}, {**_row(OURS, 1, 40, 40), "steps": 20}]
    md, _ = headline_table(success_tables(rows)[1])
    assert f"| S | `reach-v3,push-v3` | 10 | `{OURS}` | 70.0 (1) | `act:lr1e4` 80.0 (1) | **-10.0** |" in md
    assert f"| S | `reach-v3,push-v3` | 20 | `{OURS}` | 40.0 (1) | `act` 20.0 (1) | **+20.0** |" in md
    gaps = missing(rows, [])
    assert ("peers not run beside ours, so the best peer there is only the best of those run: "
            "Tier S reach-v3,push-v3 at 20 steps (no `act:lr1e4`)") in gaps


def test_a_peer_setting_beaten_by_another_setting_of_that_peer_is_not_listed_as_missing():
    from benchmark_report import headline_table

    # At 10 steps ACT at 3e-4 beat ACT at 1e-3; at 20 steps only ACT at 1e-4 ran beside ours: the 3e-4 setting is
    # missing there, the 1e-3 one is not (running it could not raise the best peer, as far as was measured).
    rows = [_row(OURS, 1, 80, 60), _row("act:lr3e4", 1, 60, 40), _row("act:lr1e3", 1, 50, 40),
            {**_row(OURS, 1, 80, 60), "steps": 20}, {**_row("act:lr1e4", 1, 30, 30), "steps": 20}]
    md, _ = headline_table(success_tables(rows)[1])
    assert (f"| S | `reach-v3,push-v3` | 20 | `{OURS}` | 70.0 (1) | `act:lr1e4` 30.0 (1) | **+40.0** |  | met | "
            "`act:lr3e4` |") in md
    assert "Tier S reach-v3,push-v3 at 20 steps (no `act:lr3e4`)" in "\n".join(missing(rows, []))
    # Level is not beaten: a setting that tied somewhere is still listed.
    rows[2] = _row("act:lr1e3", 1, 60, 40)
    md, _ = headline_table(success_tables(rows)[1])
    assert "| met | `act:lr1e3`, `act:lr3e4` |" in md


def test_a_margin_met_where_a_peer_was_not_run_says_so_in_the_headline_and_the_gaps():
    from benchmark_report import headline_table

    # ACT ran at 10 steps (re-tuned, `act:lr1e4`), not at 20, where only Diffusion Policy ran beside ours; at 30
    # steps only ACT at its defaults ran: the re-tuned setting is missing there (its missing defaults at 10 are not).
    rows = [_row(OURS, 1, 80, 60), _row("act:lr1e4", 1, 60, 40), _row("diffusion", 1, 20, 20),
            {**_row(OURS, 1, 80, 60), "steps": 20}, {**_row("diffusion", 1, 30, 30), "steps": 20},
            {**_row(OURS, 1, 80, 60), "steps": 30}, {**_row("act", 1, 30, 30), "steps": 30}]
    md, verdict = headline_table(success_tables(rows)[1])
    assert f"| S | `reach-v3,push-v3` | 10 | `{OURS}` | 70.0 (1) | `act:lr1e4` 50.0 (1) | **+20.0** |  | met |  |" in md
    assert f"| S | `reach-v3,push-v3` | 20 | `{OURS}` | 70.0 (1) | `diffusion` 30.0 (1) | **+40.0** |  | met | `act` |" in md
    assert ("Met only against the peers that were run there (not every peer was): Tier S `reach-v3,push-v3` at 20 "
            "steps, Tier S `reach-v3,push-v3` at 30 steps.") in verdict
    assert ("peers not run beside ours, so the best peer there is only the best of those run: "
            "Tier S reach-v3,push-v3 at 20 steps (no `act`), "
            "Tier S reach-v3,push-v3 at 30 steps (no `act:lr1e4`, `diffusion`)") in missing(rows, [])
    assert (f"| S | `reach-v3,push-v3` | 30 | `{OURS}` | 70.0 (1) | `act` 30.0 (1) | **+40.0** |  | met | "
            "`act:lr1e4`, `diffusion` |") in md


def test_probe_table_shows_each_denoiser_and_sampling_and_reads_rows_from_before_sampling_was_recorded():
    common = {"zero_action_l1": 0.7, "z_h_std": 0.6, "code_std": 0.66, "date": "d", "command": "python probe"}
    old = {**common, "prediction_type": "epsilon", "clip_x0": None, "steps": 1000, "last_loss": 0.361,
           "code_agreement": 0.003, "action_l1": 0.889}
    path = "outputs/bench/tier_s/medium/x/4000steps/seed1/train/checkpoints/last/pretrained_model"
    own = {**common, "denoiser": "checkpoint", "prediction_type": "sample", "steps": None, "unet_down_dims": [64, 128],
           "ddim_timestep_spacing": "trailing", "inference_steps": 2, "code_agreement": 0.287,
           "train_code_agreement": 0.3, "action_l1": 0.205, "policy_path": path}
    fresh = {**own, "denoiser": "fresh", "steps": 2000, "batch_size": 64, "lr": 1e-3, "last_loss": 0.068,
             "ddim_timestep_spacing": "leading", "inference_steps": 10, "code_agreement": 0.204}
    spread = {**fresh, "frame_selection": "evenly spaced", "held_out_frames": 148, "training_frames": 256,
              "code_agreement": 0.25}
    table = probe_table([old, own, fresh, spread])
    assert ("| `tier_s/mt10/discrete/seed1` | fresh `epsilon`, 1000 steps at batch 64 | the checkpoint's | leading "
            "| the checkpoint's | 0.361 | 0.3 % | n/a | the first 256 of each | 0.889 (0.700) |") in table
    assert ("| `tier_s/medium/x/4000steps/seed1` | the checkpoint's own `sample` (trained on all frames: both columns "
            "are a fit) | 64,128 | trailing | 2 | n/a | 28.7 % | 30.0 % | the first 256 of each | 0.205 (0.700) |") in table
    assert ("| fresh `sample`, 2000 steps at batch 64 | 64,128 | leading | 10 | 0.068 | 20.4 % | 30.0 % | the first 256 "
            "of each |") in table
    assert "| 0.068 | 25.0 % | 30.0 % | 148, 256 evenly spaced | 0.205 (0.700) |" in table
