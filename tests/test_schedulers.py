import pytest
import torch

from lerobot_discrete_policy.configuration_discrete import DiscreteConfig
from lerobot_discrete_policy.schedulers import DiscreteTwoStageSchedulerConfig, stage_of_step, stage_trains


def _optimizer():
    p1, p2 = torch.nn.Parameter(torch.zeros(1)), torch.nn.Parameter(torch.zeros(1))
    return torch.optim.AdamW([{"params": [p1], "stage": 1}, {"params": [p2], "stage": 2}], lr=1.0)


def _lrs(cfg, total):
    opt = _optimizer()
    sched = cfg.build(opt, total)
    out = []
    for _ in range(total):
        out.append([g["lr"] for g in opt.param_groups])
        opt.step()
        sched.step()
    return out


def test_each_group_learns_only_in_its_stage():
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=2, training_stage="both", vqvae_steps=4), 10)
    assert all(lr2 == 0 and lr1 > 0 for lr1, lr2 in lrs[:4])
    assert all(lr1 == 0 and lr2 > 0 for lr1, lr2 in lrs[4:-1])
    assert lrs[0][0] < lrs[2][0] == lrs[3][0] == 1.0  # warm-up then constant in stage 1
    assert lrs[4][1] < lrs[6][1] and lrs[6][1] > lrs[9][1]  # warm-up then cosine decay in stage 2


def test_overlapping_stages_give_both_groups_a_learning_rate_between_the_denoisers_start_and_stage_1s_end():
    cfg = DiscreteTwoStageSchedulerConfig(num_warmup_steps=2, training_stage="both", vqvae_steps=6,
                                          denoiser_start_step=3)
    lrs = _lrs(cfg, 10)
    assert all(lr1 > 0 and lr2 == 0 for lr1, lr2 in lrs[:3])
    assert all(lr1 > 0 and lr2 > 0 for lr1, lr2 in lrs[3:6])
    assert all(lr1 == 0 and lr2 > 0 for lr1, lr2 in lrs[6:-1])
    # Stage 2's warm-up and cosine run from its own start: the sequential schedule's, shifted 3 steps earlier.
    sequential = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=2, training_stage="both", vqvae_steps=3), 10)
    assert [lr2 for _, lr2 in lrs] == [lr2 for _, lr2 in sequential]
    assert [stage_trains(2, s, "both", 6, 3) for s in (2, 3, 9)] == [False, True, True]
    assert [stage_trains(1, s, "both", 6, 3) for s in (2, 5, 6)] == [True, True, False]


def test_single_stage_runs():
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=0, training_stage="diffusion", vqvae_steps=4), 5)
    assert all(lr1 == 0 for lr1, _ in lrs) and lrs[0][1] == 1.0
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=0, training_stage="vqvae", vqvae_steps=4), 6)
    assert all(lr1 == 1.0 and lr2 == 0 for lr1, lr2 in lrs)
    assert [stage_of_step(s, "both", 3) for s in range(5)] == [1, 1, 1, 2, 2]


def test_stage1_cosine_decays_to_zero_by_the_end_of_stage_1():
    cfg = DiscreteTwoStageSchedulerConfig(
        num_warmup_steps=2, training_stage="both", vqvae_steps=10, stage1_decay="cosine"
    )
    lrs = _lrs(cfg, 16)
    stage1 = [lr1 for lr1, _ in lrs[:10]]
    assert stage1[0] < stage1[2] == 1.0  # the same warm-up as with a constant stage 1
    assert all(a > b for a, b in zip(stage1[2:], stage1[3:]))  # then strictly decreasing
    assert stage1[-1] < 0.05
    assert lrs[10][1] > 0 and lrs[10][0] == 0  # stage 2 starts as before
    constant = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=2, training_stage="both", vqvae_steps=10), 16)
    assert [lr2 for _, lr2 in lrs] == [lr2 for _, lr2 in constant]  # stage 2 unchanged


def test_stage1_cosine_spans_the_whole_run_when_training_only_stage_1():
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=0, training_stage="vqvae", stage1_decay="cosine"), 8)
    assert lrs[0][0] == 1.0 and 0 < lrs[-1][0] < lrs[4][0] < lrs[1][0]


def test_unknown_stage1_decay_is_refused():
    with pytest.raises(ValueError, match="stage1_decay='linear'"):
        DiscreteTwoStageSchedulerConfig(stage1_decay="linear").build(_optimizer(), 10)


def test_a_run_whose_stage_2_would_never_start_is_refused_before_training():
    for vqvae_steps, steps in ((10, 10), (20_000, 5_000)):
        with pytest.raises(ValueError, match=f"vqvae_steps={vqvae_steps} .* and --steps={steps}: the latent diffusion"):
            DiscreteTwoStageSchedulerConfig(training_stage="both", vqvae_steps=vqvae_steps).build(_optimizer(), steps)
    # stage 1 to the end is fine when the stages overlap from an earlier start, or with stage 1 alone
    overlapping = DiscreteTwoStageSchedulerConfig(training_stage="both", vqvae_steps=10, denoiser_start_step=5)
    overlapping.build(_optimizer(), 10)
    DiscreteTwoStageSchedulerConfig(training_stage="vqvae", vqvae_steps=10).build(_optimizer(), 10)


def test_policy_config_passes_its_stage1_decay_to_the_scheduler():
    preset = DiscreteConfig(vqvae_steps=7, scheduler_stage1_decay="cosine").get_scheduler_preset()
    assert (preset.stage1_decay, preset.vqvae_steps) == ("cosine", 7)
    assert DiscreteConfig().get_scheduler_preset().stage1_decay == "constant"  # the default is unchanged
