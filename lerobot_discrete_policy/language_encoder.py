"""Frozen pretrained language encoder (paper: DistilBERT) with a per-instruction embedding cache."""

from __future__ import annotations

import torch
from torch import Tensor, nn


def load_text_encoder(name: str) -> nn.Module:
    """Loads the pretrained text model `name` (Hub id or local directory) with a clear error when it is missing."""
    from transformers import AutoModel

    try:
        return AutoModel.from_pretrained(name)
    except OSError as e:
        raise FileNotFoundError(
            f"Could not load the text encoder {name!r} (text_encoder_name): it is neither a local model directory "
            "nor available from the Hugging Face Hub/cache (HF_HUB_OFFLINE=1 allows the cache only). "
            f"Original error: {e}"
        ) from e


class LanguageEncoder(nn.Module):
    """Masked mean-pooled sentence embedding of a frozen pretrained transformer.

    The pretrained weights are deliberately *not* registered as a submodule: they are frozen and reloaded from
    `text_encoder_name` on construction, so they stay out of `state_dict()` and out of every checkpoint.
    A dataset has a handful of distinct instructions, so pooled embeddings are cached per token sequence.
    """

    def __init__(self, text_encoder_name: str):
        super().__init__()
        model = load_text_encoder(text_encoder_name).eval()
        model.requires_grad_(False)
        object.__setattr__(self, "text_model", model)
        self.embed_dim: int = int(model.config.hidden_size)
        self._cache: dict[bytes, Tensor] = {}

    def _apply(self, fn, recurse: bool = True):
        # `.to(device)` must move the unregistered pretrained model too; cached embeddings are then stale.
        super()._apply(fn, recurse)
        self.text_model._apply(fn)
        self._cache.clear()
        return self

    @torch.no_grad()
    def forward(self, tokens: Tensor, attention_mask: Tensor) -> Tensor:
        """(B, L) token ids and mask -> (B, embed_dim) pooled embeddings (no gradient)."""
        mask = attention_mask.bool()
        keys = [row[m].cpu().numpy().tobytes() for row, m in zip(tokens, mask, strict=True)]
        for i, k in enumerate(keys):
            if k in self._cache:
                continue
            # One instruction per forward: its embedding must not depend on which other rows shared the batch
            # (batched matmuls differ in the last bits), or a resumed run would not replay the uninterrupted one.
            out = self.text_model(input_ids=tokens[i : i + 1], attention_mask=attention_mask[i : i + 1])
            m = mask[i : i + 1].unsqueeze(-1).to(out.last_hidden_state.dtype)
            self._cache[k] = ((out.last_hidden_state * m).sum(1) / m.sum(1).clamp(min=1.0))[0]
        return torch.stack([self._cache[k] for k in keys])
