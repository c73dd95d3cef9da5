"""The few collectives that keep state changed outside the optimizer identical on every rank under DDP.

DDP averages gradients, but the codebook's data initialisation and dead-code restarts, and the latent
standardization, are computed from each rank's own batch; these make every rank take rank 0's decision or the
global-batch statistic. Without a process group they do nothing.
"""

from __future__ import annotations

import torch.distributed as dist
from torch import Tensor


def is_distributed() -> bool:
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def all_reduce_sum_(t: Tensor) -> Tensor:
    """In place: the sum of `t` over all ranks."""
    if is_distributed():
        dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return t


def broadcast_from_rank0_(t: Tensor) -> Tensor:
    """In place: rank 0's `t` on every rank."""
    if is_distributed():
        dist.broadcast(t, src=0)
    return t
