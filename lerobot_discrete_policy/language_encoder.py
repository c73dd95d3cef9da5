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
        missing = [i for i, k in enumerate(keys) if k not in self._cache]
        if missing:
            idx = torch.tensor(missing, device=tokens.device)
            out = self.text_model(input_ids=tokens[idx], attention_mask=attention_mask[idx]).last_hidden_state
            m = mask[idx].unsqueeze(-1).to(out.dtype)
            pooled = (out * m).sum(1) / m.sum(1).clamp(min=1.0)
            for j, i in enumerate(missing):
                self._cache[keys[i]] = pooled[j]
        return torch.stack([self._cache[k] for k in keys])
