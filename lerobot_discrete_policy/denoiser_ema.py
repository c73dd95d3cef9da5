"""Exponential moving average (EMA) of the stage-2 weights, the copy Diffusion Policy (Chi et al.) evaluates.

The paper is silent on it. The average is torch's own `AveragedModel` (a deep copy of the module plus an
`n_averaged` counter, both in the policy's state dict, so checkpoints carry it and a resumed run continues it); this
module adds only the decay schedule Diffusion Policy takes from diffusers' `EMAModel`: the (n+1)-th averaged step
gets decay `min(max_decay, 1 - (1 + n) ** -power)`, so the average starts at the live weights and its horizon grows
with training (power 0.75: ~100 steps after 500, ~1000 after 10 k) instead of dragging early weights along.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.optim.swa_utils import AveragedModel


class DenoiserEMA(AveragedModel):
    """EMA of `module` (the stage-2 modules in an `nn.ModuleDict`), updated by `update_parameters(live_module)`.

    Float parameters and buffers are averaged; integer and bool buffers (step counters, "statistics ready" flags)
    take the live value.
    """

    def __init__(self, module: nn.Module, power: float, max_decay: float):
        super().__init__(module, avg_fn=self._average, use_buffers=True)
        self.power = power
        self.max_decay = max_decay
        self.module.requires_grad_(False)

    def decay(self, n_averaged: int) -> float:
        """Weight of the average when the step after `n_averaged` averaged ones comes in."""
        return min(self.max_decay, 1.0 - (1.0 + n_averaged) ** -self.power)

    def _average(self, averaged: Tensor, live: Tensor, n_averaged: Tensor) -> Tensor:
        if not averaged.is_floating_point():
            return live
        return torch.lerp(averaged, live.to(averaged.dtype), 1.0 - self.decay(int(n_averaged)))

    @property
    def ready(self) -> bool:
        """True once it has averaged at least one step (before that it holds the weights it was built from)."""
        return int(self.n_averaged) > 0
