"""When an inference-only form of some weights (int8, folded norms) must be remade."""

from __future__ import annotations

from collections.abc import Iterable

from torch import Tensor


def weights_key(tensors: Iterable[Tensor]) -> tuple:
    """A key that changes when any of `tensors` is written in place (its version: an optimizer step,
    `load_state_dict`) or replaced by another storage (`.to(device)`).

    An inference tensor (a model built under `inference_mode`) has no version counter: it is keyed on storage only.
    """
    return tuple((None if t.is_inference() else t._version, t.data_ptr()) for t in tensors)
