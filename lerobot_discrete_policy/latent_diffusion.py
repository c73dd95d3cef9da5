"""The latent diffusion model of Discrete Policy (paper §Latent Diffusion Model).

A 1-D conditional UNet `H(z^k, l, o, k)` over the `n_latent` quantized tokens (channels = latent_dim) predicts the
noise; DDIM (diffusers) denoises Gaussian noise into `z_h` at inference. Latents are standardized with statistics
taken from the first stage-2 batch, because raw codebook vectors are not at the unit scale DDIM assumes.

Each block's FiLM layer reads `[step embedding, observation]`; the observation part is the larger one (2048 of
2176 inputs at the paper size with two cameras, 42 % of the UNet's weights) and does not change across DDIM steps,
so `sample` computes it once per chunk (`observation_film`) instead of once per step; the step part too, for all
DDIM steps in one matrix multiply (`step_film`), which reads its weights once per chunk instead of once per step.

The UNet's 1-D convolutions run as one matrix multiply over the unfolded token windows (`GemmConv1d`) on CPU: the
token axis is only 1-16 long, and at batch 1 PyTorch's CPU dispatch sends such inputs to its native im2col path
(`_slow_conv2d_forward`, 70 % of DDIM time at the paper size); the single GEMM takes 21-26 % off DDIM denoising and
speeds up stage-2 training (BENCHMARKS.md, "Our own bottlenecks"). The upsampling layers run likewise as one GEMM
+ fold (`GemmConvTranspose1d`): 2x faster per layer, no end-to-end change measurable beyond run-to-run noise.
With `int8_inference` those GEMMs read int8 weights at inference (`GemmWeights`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
import torch.nn.functional as F  # noqa: N812
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionConditionalResidualBlock1d,
    DiffusionConv1dBlock,
    DiffusionSinusoidalPosEmb,
)
from torch import Tensor, nn

from .configuration_discrete import DiscreteConfig
from .distributed import all_reduce_sum_
from .inference_cache import weights_key
from .observation_encoder import ObservationTokens


class GemmWeights:
    """What the two GEMM convolutions share: the weight as the matrix of one `F.linear`, and its int8 form.

    `int8_inference` (set by `use_int8_gemms_`) makes an eval-mode CPU forward without autograd (`torch.no_grad` or
    `inference_mode`, as `select_action` runs) read int8 weights: quantized per output channel (symmetric), packed
    for fbgemm/oneDNN once and reused until the weight changes (an optimizer step or `load_state_dict` bumps its
    version), with the activations quantized per call (`linear_dynamic`). Why: at batch 1 every DDIM step reads all
    of the denoiser's weights from memory, and int8 reads a quarter of float32's bytes. Training mode, a forward
    that records gradients, and other devices keep float32.
    """

    weight: Tensor
    weight_matrix: Tensor | None = None  # set by `gemm_weights_cast_once` for the duration of one DDIM chunk
    int8_inference: bool = False
    _int8_weight: tuple[tuple, torch.ScriptObject] | None = None  # (weights_key, packed)

    def gemm_matrix(self) -> Tensor:
        """The weight as the `F.linear` matrix: (out_features, in_features)."""
        raise NotImplementedError

    def gemm(self, x: Tensor, bias: Tensor | None) -> Tensor:
        """x: (B, T, in_features) -> (B, T, out_features) = `F.linear(x, gemm_matrix(), bias)`."""
        if self.int8_inference and not self.training and not torch.is_grad_enabled():
            key = weights_key([self.weight])
            if self._int8_weight is None or self._int8_weight[0] != key:
                self._int8_weight = (key, pack_int8_linear(self.gemm_matrix().detach(), bias))
            return torch.ops.quantized.linear_dynamic(x.float().contiguous(), self._int8_weight[1], True)
        matrix = self.weight_matrix if self.weight_matrix is not None else self.gemm_matrix()
        return F.linear(x, matrix, bias)


def pack_int8_linear(weight: Tensor, bias: Tensor | None) -> torch.ScriptObject:
    """(out_features, in_features) float weight -> the packed int8 weight `torch.ops.quantized.linear_dynamic`
    takes: per-output-channel symmetric scales (a row's largest magnitude maps to 127)."""
    weight = weight.float().contiguous()
    scales = (weight.abs().amax(dim=1) / 127).clamp(min=1e-12).double()
    zero_points = torch.zeros(weight.shape[0], dtype=torch.long)
    q = torch.quantize_per_channel(weight, scales, zero_points, 0, torch.qint8)
    return torch.ops.quantized.linear_prepack(q, None if bias is None else bias.detach().float())


class GemmConv1d(GemmWeights, nn.Conv1d):
    """`nn.Conv1d` (zero padding, no dilation, one group) computed on CPU as unfold + one `F.linear`.

    Same parameters, state-dict keys and output (to float rounding) as the convolution it replaces. Other devices
    keep the stock convolution (their kernels were not measured to be slow here).
    """

    def gemm_matrix(self) -> Tensor:
        """(out_channels, in_channels * kernel_size)."""
        return self.weight.reshape(self.out_channels, -1)

    def forward(self, x: Tensor) -> Tensor:
        """x: (B, in_channels, T) -> (B, out_channels, T_out)."""
        if x.device.type != "cpu":
            return super().forward(x)
        (k,), (stride,), (pad,) = self.kernel_size, self.stride, self.padding
        windows = F.pad(x, (pad, pad)).unfold(2, k, stride)  # (B, C_in, T_out, k)
        b, c_in, t_out, _ = windows.shape
        windows = windows.permute(0, 2, 1, 3).reshape(b, t_out, c_in * k)
        return self.gemm(windows, self.bias).transpose(1, 2)


class GemmConvTranspose1d(GemmWeights, nn.ConvTranspose1d):
    """`nn.ConvTranspose1d` (zero padding, no dilation, one group, no output padding) on CPU as one GEMM + fold.

    A transposed convolution scatters `x[:, :, s] @ W[:, :, k]` to output position `s * stride - padding + k`;
    `F.fold` is that scatter-add. Why: at batch 1 PyTorch runs this layer through its native
    `slow_conv_transpose2d` (9 % of a paper-size DDIM chunk after `GemmConv1d`). Same parameters, state-dict keys
    and output (to float rounding) as the layer it replaces; other devices keep the stock kernel.
    """

    def gemm_matrix(self) -> Tensor:
        """(out_channels * kernel_size, in_channels): a transposed view of the weight."""
        return self.weight.reshape(self.in_channels, -1).T

    def forward(self, x: Tensor, output_size: list[int] | None = None) -> Tensor:
        """x: (B, in_channels, T) -> (B, out_channels, (T - 1) * stride - 2 * padding + kernel_size)."""
        if x.device.type != "cpu" or output_size is not None:
            return super().forward(x, output_size)
        (k,), (stride,), (pad,) = self.kernel_size, self.stride, self.padding
        b, c_in, t = x.shape
        t_out = (t - 1) * stride - 2 * pad + k
        columns = self.gemm(x.transpose(1, 2), None).transpose(1, 2)  # (B, C_out*k, T)
        y = F.fold(columns, output_size=(1, t_out), kernel_size=(1, k), stride=(1, stride), padding=(0, pad))
        y = y.squeeze(2)
        return y if self.bias is None else y + self.bias[None, :, None]


@contextmanager
def gemm_weights_cast_once(module: nn.Module) -> Iterator[None]:
    """Under CPU autocast (`--policy.use_amp=true`), each GEMM convolution's weight matrix is cast to the autocast
    dtype once for the duration instead of at every call.

    Why: autocast reuses a cast only for leaf parameters, and the matrix is a reshape of one, so at batch 1 every DDIM
    step would re-read the float32 weights to cast them (measured: DDIM-10 denoising slower in bf16 than in float32).
    The values are the ones autocast's own cast gives. Outside autocast, or off CPU, nothing changes.
    """
    if not torch.is_autocast_enabled("cpu"):
        yield
        return
    dtype = torch.get_autocast_dtype("cpu")
    convs = [m for m in module.modules() if isinstance(m, GemmWeights) and not m.int8_inference]
    try:
        for m in convs:
            m.weight_matrix = m.gemm_matrix().to(dtype)
        yield
    finally:
        for m in convs:
            m.weight_matrix = None


def use_int8_gemms_(module: nn.Module) -> nn.Module:
    """Makes every GEMM convolution inside `module` run in int8 in eval mode on CPU (`GemmWeights`). Returns it."""
    for m in module.modules():
        if isinstance(m, GemmWeights):
            m.int8_inference = True
    return module


def use_gemm_convs_(module: nn.Module) -> nn.Module:
    """Turns every plain `nn.Conv1d` / `nn.ConvTranspose1d` inside `module` into its GEMM form in place.

    The class is swapped on the existing objects, so parameters are neither copied nor re-initialized (no random
    numbers are drawn: seeds give the same weights as with the stock layers). Returns `module`.
    """
    gemm_class = {nn.Conv1d: GemmConv1d, nn.ConvTranspose1d: GemmConvTranspose1d}
    for conv in module.modules():
        if type(conv) not in gemm_class:
            continue
        if (conv.padding_mode != "zeros" or conv.dilation != (1,) or conv.groups != 1
                or isinstance(conv.padding, str) or conv.output_padding != (0,)):  # fmt: skip
            raise ValueError(
                f"{gemm_class[type(conv)].__name__} supports zero padding, dilation 1, groups 1, integer padding and "
                f"no output padding; got padding_mode={conv.padding_mode!r}, dilation={conv.dilation}, "
                f"groups={conv.groups}, padding={conv.padding!r}, output_padding={conv.output_padding}"
            )
        conv.__class__ = gemm_class[type(conv)]
    return module


class FiLMResidualBlock1d(DiffusionConditionalResidualBlock1d):
    """LeRobot's conditional residual block with its FiLM input split into step and observation parts.

    `Linear(Mish([s; c])) = W_s Mish(s) + (W_c Mish(c) + b)` exactly (Mish is elementwise), so each part can be
    computed apart: the observation's once per chunk, the step's once per chunk for all DDIM steps together.
    Parameters and state-dict keys are those of the parent block.
    """

    def __init__(self, in_channels: int, out_channels: int, step_embed_dim: int, **kwargs):
        super().__init__(in_channels, out_channels, **kwargs)
        self.step_embed_dim = step_embed_dim

    def observation_film_parameters(self) -> tuple[Tensor, Tensor]:
        """The FiLM layer's observation columns and bias: (cond_channels, global_cond_dim), (cond_channels,)."""
        linear = self.cond_encoder[1]
        return linear.weight[:, self.step_embed_dim :], linear.bias

    def observation_film(self, global_cond: Tensor) -> Tensor:
        """(B, global_cond_dim) -> the observation's share of the FiLM output, (B, cond_channels)."""
        return F.linear(F.mish(global_cond), *self.observation_film_parameters())

    def step_film(self, step_embed: Tensor) -> Tensor:
        """(S, step_embed_dim) -> the diffusion step's share of the FiLM output, (S, cond_channels)."""
        return F.linear(F.mish(step_embed), self.cond_encoder[1].weight[:, : self.step_embed_dim])

    def forward(self, x: Tensor, film: Tensor) -> Tensor:
        """x: (B, in_channels, T), film: `step_film + observation_film`, (B, cond_channels)."""
        out = self.conv1(x)
        if self.use_film_scale_modulation:
            out = film[:, : self.out_channels, None] * out + film[:, self.out_channels :, None]
        else:
            out = out + film[:, :, None]
        return self.conv2(out) + self.residual_conv(x)


class LatentUnet1d(nn.Module):
    """Conditional 1-D UNet over the token axis with FiLM conditioning on (diffusion step, observation).

    Input and output are both (B, n_latent, latent_dim), as the paper requires. A level halves the token axis
    only while it is even, so 1, 8 or 16 latent tokens all work.
    """

    def __init__(
        self,
        latent_dim: int,
        n_latent: int,
        global_cond_dim: int,
        down_dims: list[int],
        kernel_size: int,
        n_groups: int,
        step_embed_dim: int,
        use_film_scale_modulation: bool,
    ):
        super().__init__()
        self.step_encoder = nn.Sequential(
            DiffusionSinusoidalPosEmb(step_embed_dim),
            nn.Linear(step_embed_dim, step_embed_dim * 4),
            nn.Mish(),
            nn.Linear(step_embed_dim * 4, step_embed_dim),
        )
        block = {
            "cond_dim": step_embed_dim + global_cond_dim,
            "step_embed_dim": step_embed_dim,
            "kernel_size": kernel_size,
            "n_groups": n_groups,
            "use_film_scale_modulation": use_film_scale_modulation,
        }
        in_out = list(zip([latent_dim, *down_dims[:-1]], down_dims, strict=True))
        length, resample = n_latent, []
        for i in range(len(in_out)):
            can_halve = i < len(in_out) - 1 and length % 2 == 0 and length >= 2
            resample.append(can_halve)
            length = length // 2 if can_halve else length

        self.down = nn.ModuleList(
            nn.ModuleList(
                [
                    FiLMResidualBlock1d(c_in, c_out, **block),
                    FiLMResidualBlock1d(c_out, c_out, **block),
                    nn.Conv1d(c_out, c_out, 3, 2, 1) if halve else nn.Identity(),
                ]
            )
            for (c_in, c_out), halve in zip(in_out, resample, strict=True)
        )
        self.mid = nn.ModuleList(
            [FiLMResidualBlock1d(down_dims[-1], down_dims[-1], **block) for _ in range(2)]
        )
        self.up = nn.ModuleList(
            nn.ModuleList(
                [
                    FiLMResidualBlock1d(c_out * 2, c_in, **block),
                    FiLMResidualBlock1d(c_in, c_in, **block),
                    nn.ConvTranspose1d(c_in, c_in, 4, 2, 1) if halve else nn.Identity(),
                ]
            )
            for (c_in, c_out), halve in reversed(list(zip(in_out[1:], resample[:-1], strict=True)))
        )
        self.final = nn.Sequential(
            DiffusionConv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups=n_groups),
            nn.Conv1d(down_dims[0], latent_dim, 1),
        )
        use_gemm_convs_(self)

    def blocks(self) -> list[FiLMResidualBlock1d]:
        """The FiLM blocks in the order `forward` runs them."""
        return [m for m in [*self.down.modules(), *self.mid, *self.up.modules()] if isinstance(m, FiLMResidualBlock1d)]

    def observation_film(self, global_cond: Tensor) -> list[Tensor]:
        """(B, global_cond_dim) -> each block's observation FiLM term (B, cond_channels), reusable across steps."""
        return [block.observation_film(global_cond) for block in self.blocks()]

    def step_film(self, timestep: Tensor) -> list[Tensor]:
        """(S,) diffusion steps -> each block's step FiLM term, (S, cond_channels)."""
        step = self.step_encoder(timestep)
        return [block.step_film(step) for block in self.blocks()]

    def forward(self, x: Tensor, timestep: Tensor, global_cond: Tensor) -> Tensor:
        """x: (B, n_latent, latent_dim), timestep: (B,), global_cond: (B, global_cond_dim) -> like x."""
        films = zip(self.step_film(timestep), self.observation_film(global_cond), strict=True)
        return self.denoise(x, [s + o for s, o in films])

    def denoise(self, x: Tensor, film: list[Tensor]) -> Tensor:
        """x: (B, n_latent, latent_dim) and each block's FiLM output (B, cond_channels) -> like x."""
        films = iter(film)
        x = x.transpose(1, 2)
        skips = []
        for res1, res2, downsample in self.down:
            x = res1(x, next(films))
            x = res2(x, next(films))
            skips.append(x)
            x = downsample(x)
        for res in self.mid:
            x = res(x, next(films))
        for res1, res2, upsample in self.up:
            x = torch.cat([x, skips.pop()], dim=1)
            x = res1(x, next(films))
            x = upsample(res2(x, next(films)))
        return self.final(x).transpose(1, 2)


class DenoiserCondition(nn.Module):
    """The observation `o` and instruction `l` as the one vector the denoiser's FiLM layers read.

    Every vector feature (language, proprioception, environment state) as it is, then each camera's feature map
    per `config.denoiser_image_condition`: `mean` averages it over positions; `flatten` projects the flattened map
    with a linear layer of its own (trained in stage 2 with the denoiser), keeping where things are in the image.
    """

    def __init__(self, config: DiscreteConfig, n_vector: int, image_map_sizes: list[tuple[int, int]]):
        super().__init__()
        d = config.hidden_dim
        self.flatten_proj = (
            nn.ModuleList(nn.Linear(h * w * d, d) for h, w in image_map_sizes)
            if config.denoiser_image_condition == "flatten"
            else None
        )
        self.dim = (n_vector + len(image_map_sizes)) * d

    def forward(self, obs: ObservationTokens) -> Tensor:
        """-> (B, dim): vector features, then one `hidden_dim` vector per camera."""
        if self.flatten_proj is None:
            images = [m.mean(dim=(2, 3)) for m in obs.image_maps]
        else:
            images = [proj(m.flatten(1)) for proj, m in zip(self.flatten_proj, obs.image_maps, strict=True)]
        return torch.cat([obs.vector_features.flatten(1), *images], dim=-1)


class LatentDiffusion(nn.Module):
    """Denoiser `H` plus its DDIM noise scheduler and the latent standardization."""

    def __init__(self, config: DiscreteConfig, global_cond_dim: int):
        super().__init__()
        self.config = config
        self.denoiser = LatentUnet1d(
            latent_dim=config.latent_dim,
            n_latent=config.n_latent,
            global_cond_dim=global_cond_dim,
            down_dims=list(config.unet_down_dims),
            kernel_size=config.unet_kernel_size,
            n_groups=config.unet_n_groups,
            step_embed_dim=config.diffusion_step_embed_dim,
            use_film_scale_modulation=config.use_film_scale_modulation,
        )
        if config.int8_inference:
            use_int8_gemms_(self.denoiser)
        self.noise_scheduler = DDIMScheduler(
            num_train_timesteps=config.num_train_timesteps,
            beta_start=config.beta_start,
            beta_end=config.beta_end,
            beta_schedule=config.beta_schedule,
            clip_sample=False,
            set_alpha_to_one=True,
            prediction_type=config.prediction_type,
            timestep_spacing=config.ddim_timestep_spacing,
        )
        self.register_buffer("latent_mean", torch.zeros(config.latent_dim))
        self.register_buffer("latent_std", torch.ones(()))
        self.register_buffer("latent_stats_ready", torch.zeros((), dtype=torch.bool))

    @torch.no_grad()
    def fit_latent_stats(self, z_e: Tensor) -> None:
        """Fixes the standardization from a batch of target latents (B, n_latent, latent_dim), once.

        Per-dimension mean, one scalar std over all centred entries; under DDP both over the global batch.
        """
        if bool(self.latent_stats_ready):
            return
        flat = z_e.reshape(-1, z_e.shape[-1])
        n = all_reduce_sum_(torch.tensor(float(flat.shape[0]), device=flat.device))
        mean = all_reduce_sum_(flat.sum(0)) / n
        sq = all_reduce_sum_((flat - mean).pow(2).sum())
        self.latent_mean.copy_(mean)
        self.latent_std.copy_((sq / (n * flat.shape[1] - 1)).sqrt().clamp(min=1e-3))
        self.latent_stats_ready.fill_(True)

    def loss(self, z_e: Tensor, global_cond: Tensor) -> Tensor:
        """`‖ε − H(z_e^k, l, o, k)‖²` (epsilon objective) on standardized latents."""
        self.fit_latent_stats(z_e)
        x0 = (z_e - self.latent_mean) / self.latent_std
        noise = torch.randn_like(x0)
        t = torch.randint(0, self.config.num_train_timesteps, (x0.shape[0],), device=x0.device)
        pred = self.denoiser(self.noise_scheduler.add_noise(x0, noise, t), t, global_cond)
        target = noise if self.config.prediction_type == "epsilon" else x0
        return F.mse_loss(pred, target)

    @torch.no_grad()
    def sample(self, global_cond: Tensor, noise: Tensor | None = None) -> Tensor:
        """K DDIM steps from Gaussian noise -> `z_h`: (B, n_latent, latent_dim) in codebook units."""
        b = global_cond.shape[0]
        shape = (b, self.config.n_latent, self.config.latent_dim)
        # The DDIM recursion stays in the latents' float32 when the denoiser runs under mixed precision
        # (`--policy.use_amp=true`): only the network's forward passes are in bf16.
        dtype = self.latent_mean.dtype
        x = noise.to(dtype) if noise is not None else torch.randn(shape, device=global_cond.device, dtype=dtype)
        self.noise_scheduler.set_timesteps(self.config.num_inference_steps)
        timesteps = self.noise_scheduler.timesteps
        observation_film = self.denoiser.observation_film(global_cond)
        step_film = self.denoiser.step_film(timesteps.to(global_cond.device))  # each block: (K, cond_channels)
        with gemm_weights_cast_once(self.denoiser):
            for k, t in enumerate(timesteps):
                film = [o + s[k] for o, s in zip(observation_film, step_film, strict=True)]
                x = self.noise_scheduler.step(self.denoiser.denoise(x, film).to(dtype), t, x).prev_sample
        return x * self.latent_std + self.latent_mean
