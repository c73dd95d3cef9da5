"""Stage-aware learning-rate schedule for Discrete Policy's two training stages.

`lerobot-train` builds one optimizer and one scheduler before step 0, so both stages' parameters live in it from
the start. Each param group carries a `"stage"` key (1: VQ-VAE and observation encoders, 2: latent diffusion
model); this schedule gives a group its learning rate only while its stage trains. With
`denoiser_start_step` before `vqvae_steps` the two stages' steps overlap: both kinds of group learn there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lerobot.optim.schedulers import LRSchedulerConfig
from torch.optim import Optimizer
from torch.optim.lr_scheduler import LambdaLR

STAGE1_LR_DECAYS = ("constant", "cosine")


def stage_of_step(step: int, training_stage: str, vqvae_steps: int) -> int:
    """The training stage (1 or 2) that optimizer step `step` (0-based) belongs to."""
    if training_stage == "vqvae":
        return 1
    if training_stage == "diffusion":
        return 2
    return 1 if step < vqvae_steps else 2


def denoiser_start(vqvae_steps: int, denoiser_start_step: int | None) -> int:
    """First optimizer step of the latent diffusion model under `training_stage=both`."""
    return vqvae_steps if denoiser_start_step is None else denoiser_start_step


def stage_trains(
    stage: int, step: int, training_stage: str, vqvae_steps: int, denoiser_start_step: int | None = None
) -> bool:
    """Whether the modules of `stage` (1: VQ-VAE and observation encoders, 2: latent diffusion model) train at
    optimizer step `step`; under `training_stage=both` stage 1 trains before `vqvae_steps`, stage 2 from
    `denoiser_start(...)` on."""
    if training_stage != "both":
        return stage_of_step(step, training_stage, vqvae_steps) == stage
    if stage == 1:
        return step < vqvae_steps
    return step >= denoiser_start(vqvae_steps, denoiser_start_step)


@dataclass
class _StageLambda:
    """LR multiplier of one param group; a plain object so LambdaLR can save and restore it."""

    group_stage: int
    training_stage: str
    vqvae_steps: int
    num_warmup_steps: int
    num_training_steps: int
    stage1_decay: str = "constant"
    denoiser_start_step: int | None = None

    def __call__(self, step: int) -> float:
        if not stage_trains(self.group_stage, step, self.training_stage, self.vqvae_steps, self.denoiser_start_step):
            return 0.0
        stage2_of_both = self.group_stage == 2 and self.training_stage == "both"
        stage_start = denoiser_start(self.vqvae_steps, self.denoiser_start_step) if stage2_of_both else 0
        local = step - stage_start
        if local < self.num_warmup_steps:
            return float(local + 1) / float(self.num_warmup_steps + 1)
        if self.group_stage == 1 and self.stage1_decay == "constant":
            return 1.0
        ends_early = self.group_stage == 1 and self.training_stage == "both"
        stage_end = self.vqvae_steps if ends_early else self.num_training_steps
        stage_len = max(1, stage_end - stage_start - self.num_warmup_steps)
        progress = min(1.0, float(local - self.num_warmup_steps) / stage_len)
        return 0.5 * (1.0 + math.cos(math.pi * progress))


@LRSchedulerConfig.register_subclass("discrete_two_stage")
@dataclass
class DiscreteTwoStageSchedulerConfig(LRSchedulerConfig):
    """Warm-up then constant (or cosine-decayed) LR for stage 1, warm-up then cosine decay for stage 2; 0 outside a
    group's stage.

    Attributes:
        num_warmup_steps: Linear warm-up steps at the start of each stage.
        training_stage: `both`, `vqvae` or `diffusion` (see `DiscreteConfig.training_stage`).
        vqvae_steps: Stage-1 steps when `training_stage=both`.
        stage1_decay: `constant` or `cosine` (decays to 0 by the end of stage 1).
        denoiser_start_step: First stage-2 step when `training_stage=both`, or None for `vqvae_steps` (see
            `DiscreteConfig.denoiser_start_step`).
    """

    num_warmup_steps: int = 500
    training_stage: str = "both"
    vqvae_steps: int = 20_000
    stage1_decay: str = "constant"
    denoiser_start_step: int | None = None

    def build(self, optimizer: Optimizer, num_training_steps: int) -> LambdaLR:
        if self.stage1_decay not in STAGE1_LR_DECAYS:
            raise ValueError(f"stage1_decay={self.stage1_decay!r} must be one of {STAGE1_LR_DECAYS}.")
        start = denoiser_start(self.vqvae_steps, self.denoiser_start_step)
        if self.training_stage == "both" and start >= num_training_steps:
            # Caught here because the scheduler is the one place that sees both the stage split and `--steps`.
            raise ValueError(
                f"training_stage='both' with vqvae_steps={self.vqvae_steps} (stage 2 starts at step {start}) and "
                f"--steps={num_training_steps}: the latent diffusion model would never train. Set "
                "--policy.vqvae_steps below --steps (the paper trains stage 2 after stage 1), or "
                "--policy.training_stage=vqvae to train the VQ-VAE alone."
            )
        lambdas = []
        for i, group in enumerate(optimizer.param_groups):
            if group.get("stage") not in (1, 2):
                raise ValueError(
                    f"param group {i} has no 'stage' key (1 or 2); the discrete_two_stage scheduler needs the "
                    "param groups of DiscretePolicy.get_optim_params()."
                )
            lambdas.append(
                _StageLambda(
                    group["stage"],
                    self.training_stage,
                    self.vqvae_steps,
                    self.num_warmup_steps,
                    num_training_steps,
                    self.stage1_decay,
                    self.denoiser_start_step,
                )
            )
        return LambdaLR(optimizer, lambdas, -1)
