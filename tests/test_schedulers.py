import torch

from lerobot_discrete_policy.schedulers import DiscreteTwoStageSchedulerConfig, stage_of_step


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


def test_single_stage_runs():
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=0, training_stage="diffusion", vqvae_steps=4), 5)
    assert all(lr1 == 0 for lr1, _ in lrs) and lrs[0][1] == 1.0
    lrs = _lrs(DiscreteTwoStageSchedulerConfig(num_warmup_steps=0, training_stage="vqvae", vqvae_steps=4), 6)
    assert all(lr1 == 1.0 and lr2 == 0 for lr1, lr2 in lrs)
    assert [stage_of_step(s, "both", 3) for s in range(5)] == [1, 1, 1, 2, 2]
