"""The action VQ-VAE of Discrete Policy (paper §Vector Quantized Autoencoder for Multimodal Action).

Encoder `E(a_{t:t+h}, m)` -> `z` (n_latent embeddings of dim f), bottleneck `S` (nearest code per embedding), and
decoder `D(z_e, l, o)` that reconstructs the chunk while attending to observation and language tokens.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from .configuration_discrete import DiscreteConfig
from .distributed import all_reduce_sum_, broadcast_from_rank0_


def _transformer_layer_kwargs(config: DiscreteConfig) -> dict:
    return {
        "d_model": config.hidden_dim,
        "nhead": config.n_heads,
        "dim_feedforward": config.dim_feedforward,
        "dropout": config.dropout,
        "activation": "gelu",
        "batch_first": True,
        "norm_first": True,
    }


@dataclass
class QuantizerOutput:
    """z_q: (B, n_latent, f) quantized embeddings with straight-through gradient to `z`;
    indices: (B, n_latent) chosen codes; codebook_loss: ‖sg(z) − z_e‖²; commitment_loss: ‖z − sg(z_e)‖²."""

    z_q: Tensor
    indices: Tensor
    codebook_loss: Tensor
    commitment_loss: Tensor


class VectorQuantizer(nn.Module):
    """Bottleneck `S`: replaces each latent embedding by its nearest codebook entry `e_j`, j = argmin ‖z − e_i‖₂.

    Plain VQ-VAE codebooks collapse onto a few codes (seen here: one code in use after 100 steps), which leaves
    the decoder nothing to decode. Two standard remedies, both on by default and off with the config flags:
    data-dependent initialisation (the codebook starts as encoder outputs of the first training batch) and
    dead-code restarts (a code whose moving-average usage falls below `dead_code_threshold` is moved onto a random
    encoder output of the current batch).
    """

    def __init__(self, codebook_size: int, latent_dim: int, data_init: bool = True, dead_code_threshold: float = 0.0):
        super().__init__()
        self.codebook = nn.Embedding(codebook_size, latent_dim)
        nn.init.normal_(self.codebook.weight)
        self.data_init = data_init
        self.dead_code_threshold = dead_code_threshold
        self.usage_decay = 0.99
        self.register_buffer("initialized", torch.tensor(not data_init))
        # Moving average of how often each code is picked per batch; starts at 1 so new codes get a grace period.
        self.register_buffer("ema_usage", torch.ones(codebook_size))
        # The same picks, summed with decay and no grace period: what `health()` reports.
        self.register_buffer("recent_picks", torch.zeros(codebook_size))

    @torch.no_grad()
    def _track_and_maintain(self, z: Tensor) -> None:
        """Counts the codes this training batch picks; data init and dead-code restarts when enabled."""
        flat = z.detach().reshape(-1, z.shape[-1])
        codes = self.codebook.weight
        # Under DDP every rank keeps the same codebook: usage is counted over the global batch (so all ranks
        # restart the same codes) and the new code vectors are rank 0's picks.
        if not bool(self.initialized):
            pick = torch.randint(0, flat.shape[0], (codes.shape[0],), device=flat.device)
            codes.copy_(flat[pick] + 1e-3 * flat.std() * torch.randn_like(codes))
            broadcast_from_rank0_(codes)
            self.initialized.fill_(True)
            return
        counts = torch.bincount(self.nearest_code(flat), minlength=codes.shape[0]).to(self.ema_usage.dtype)
        all_reduce_sum_(counts)
        self.recent_picks.mul_(self.usage_decay).add_(counts)
        if self.dead_code_threshold <= 0:
            return
        self.ema_usage.mul_(self.usage_decay).add_(counts, alpha=1 - self.usage_decay)
        dead = self.ema_usage < self.dead_code_threshold
        n_dead = int(dead.sum())
        if n_dead:
            pick = torch.randint(0, flat.shape[0], (n_dead,), device=flat.device)
            codes[dead] = flat[pick]
            broadcast_from_rank0_(codes)
            self.ema_usage[dead] = 1.0

    def health(self) -> dict:
        """Codebook health over the recent training batches (pick counts decayed by `usage_decay` per batch, i.e.
        a window of ~100 batches): codes picked at least once, perplexity of the pick distribution, histogram."""
        picks = self.recent_picks.detach().cpu()
        return {
            "codebook_size": int(picks.numel()),
            "codes_in_use": int((picks >= 1).sum()),
            "perplexity": self._perplexity(picks),
            "recent_picks": [round(float(v), 3) for v in picks],
        }

    def nearest_code(self, z: Tensor) -> Tensor:
        """z: (..., f) -> (...) index of the nearest code (squared Euclidean distance)."""
        # In float32 even under mixed precision (`--policy.use_amp=true`): a bf16 matmul's rounding is larger than
        # the gap between neighbouring codes, and a wrong code decodes to another action chunk.
        with torch.autocast(device_type=z.device.type, enabled=False):
            flat = z.reshape(-1, z.shape[-1]).float()
            codes = self.codebook.weight.float()
            dist = flat.pow(2).sum(-1, keepdim=True) - 2 * flat @ codes.t() + codes.pow(2).sum(-1)[None]
        return dist.argmin(-1).view(z.shape[:-1])

    def snap(self, z: Tensor) -> Tensor:
        """`S(z)` without gradient bookkeeping, used at inference on the denoised `z_h`: (B, N, f) -> (B, N, f)."""
        return self.codebook(self.nearest_code(z))

    def forward(self, z: Tensor) -> QuantizerOutput:
        if self.training:
            self._track_and_maintain(z)
        indices = self.nearest_code(z)
        z_e = self.codebook(indices)
        codebook_loss = F.mse_loss(z_e, z.detach())
        commitment_loss = F.mse_loss(z, z_e.detach())
        z_q = z + (z_e - z).detach()  # straight-through estimator
        return QuantizerOutput(z_q, indices, codebook_loss, commitment_loss)

    @staticmethod
    def usage(indices: Tensor, codebook_size: int) -> tuple[float, int]:
        """Perplexity of the code distribution in `indices` and the number of distinct codes used."""
        counts = torch.bincount(indices.flatten(), minlength=codebook_size).float()
        return VectorQuantizer._perplexity(counts), int((counts > 0).sum())

    @staticmethod
    def _perplexity(counts: Tensor) -> float:
        """exp(entropy) of the distribution proportional to `counts` (0 when there are none)."""
        total = float(counts.sum())
        if total <= 0:
            return 0.0
        probs = counts[counts > 0] / total
        return float((-(probs * probs.log()).sum()).exp())


class ActionEncoder(nn.Module):
    """`E(a_{t:t+h}, m)`: transformer encoder over [n_latent learned queries, proprioception, action steps]; the
    outputs at the query positions, projected to `latent_dim`, are `z`. It never sees images or language."""

    def __init__(self, config: DiscreteConfig, action_dim: int, state_dim: int | None):
        super().__init__()
        d = config.hidden_dim
        self.n_latent = config.n_latent
        self.action_proj = nn.Linear(action_dim, d)
        self.state_proj = nn.Linear(state_dim, d) if state_dim is not None else None
        n_tokens = config.n_latent + config.chunk_size + (1 if state_dim is not None else 0)
        self.latent_queries = nn.Parameter(torch.randn(config.n_latent, d) * 0.02)
        self.pos_embed = nn.Parameter(torch.randn(n_tokens, d) * 0.02)
        layer = nn.TransformerEncoderLayer(**_transformer_layer_kwargs(config))
        self.transformer = nn.TransformerEncoder(layer, config.n_encoder_layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.to_latent = nn.Linear(d, config.latent_dim)

    def forward(self, actions: Tensor, state: Tensor | None) -> Tensor:
        """actions: (B, h, action_dim), state: (B, state_dim) or None -> z: (B, n_latent, latent_dim)."""
        b = actions.shape[0]
        parts = [self.latent_queries.expand(b, -1, -1)]
        if self.state_proj is not None:
            parts.append(self.state_proj(state).unsqueeze(1))
        parts.append(self.action_proj(actions))
        x = torch.cat(parts, dim=1) + self.pos_embed
        x = self.norm(self.transformer(x))
        return self.to_latent(x[:, : self.n_latent])


class ActionDecoder(nn.Module):
    """`D(z_e, l, o)`: a transformer decoder whose `h` learned action queries attend to the quantized latent
    tokens together with the observation and language tokens, and regress the action chunk."""

    def __init__(self, config: DiscreteConfig, action_dim: int):
        super().__init__()
        d = config.hidden_dim
        self.latent_proj = nn.Linear(config.latent_dim, d)
        self.latent_pos = nn.Parameter(torch.randn(config.n_latent, d) * 0.02)
        self.action_queries = nn.Parameter(torch.randn(config.chunk_size, d) * 0.02)
        layer = nn.TransformerDecoderLayer(**_transformer_layer_kwargs(config))
        self.transformer = nn.TransformerDecoder(layer, config.n_decoder_layers)
        self.norm = nn.LayerNorm(d)
        self.action_head = nn.Linear(d, action_dim)

    def forward(self, z_e: Tensor, obs_tokens: Tensor) -> Tensor:
        """z_e: (B, n_latent, latent_dim), obs_tokens: (B, n_obs_tokens, hidden_dim) -> (B, h, action_dim)."""
        memory = torch.cat([self.latent_proj(z_e) + self.latent_pos, obs_tokens], dim=1)
        queries = self.action_queries.expand(z_e.shape[0], -1, -1)
        return self.action_head(self.norm(self.transformer(queries, memory)))


@dataclass
class VQVAEOutput:
    """actions_hat: (B, h, action_dim); quantized: the bottleneck's output for the chunk's latents."""

    actions_hat: Tensor
    quantized: QuantizerOutput


class ActionVQVAE(nn.Module):
    """Encoder, bottleneck and decoder of stage 1."""

    def __init__(self, config: DiscreteConfig, action_dim: int, state_dim: int | None):
        super().__init__()
        self.encoder = ActionEncoder(config, action_dim, state_dim)
        self.quantizer = VectorQuantizer(
            config.codebook_size, config.latent_dim, config.codebook_data_init, config.dead_code_threshold
        )
        self.decoder = ActionDecoder(config, action_dim)

    def quantize_chunk(self, actions: Tensor, state: Tensor | None) -> QuantizerOutput:
        """`S(E(a, m))`: (B, h, action_dim) -> quantized latents (B, n_latent, latent_dim)."""
        return self.quantizer(self.encoder(actions, state))

    def forward(self, actions: Tensor, state: Tensor | None, obs_tokens: Tensor) -> VQVAEOutput:
        quantized = self.quantize_chunk(actions, state)
        return VQVAEOutput(self.decoder(quantized.z_q, obs_tokens), quantized)


def vq_loss(
    actions_hat: Tensor, actions: Tensor, quantized: QuantizerOutput, beta: float, action_is_pad: Tensor | None
) -> tuple[Tensor, Tensor]:
    """The paper's `L_vq = ‖â − a‖₁ + β‖sg(z) − z_e‖² + β‖z − sg(z_e)‖²`, L1 averaged over non-padded steps.

    Returns (total loss, reconstruction L1).
    """
    l1 = chunk_l1(actions_hat, actions, action_is_pad)
    return l1 + beta * quantized.codebook_loss + beta * quantized.commitment_loss, l1


def chunk_l1(actions_hat: Tensor, actions: Tensor, action_is_pad: Tensor | None) -> Tensor:
    """Mean |â − a| over the chunk's real (non-padded) steps: (B, h, action_dim) twice, (B, h) -> scalar."""
    l1 = (actions_hat - actions).abs()
    if action_is_pad is None:
        return l1.mean()
    valid = (~action_is_pad).unsqueeze(-1).to(l1.dtype)
    return (l1 * valid).sum() / (valid.sum() * l1.shape[-1]).clamp(min=1.0)
