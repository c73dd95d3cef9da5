"""Observation encoder: FiLM-conditioned vision backbone per camera, proprioception MLP, language projection.

Paper §Network Architecture: EfficientNet-B3 for RGB, language fused by FiLM layers, proprioception projected by an
MLP to 512; every observation feature becomes a token the VQ-VAE decoder attends to.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
import torch.nn.functional as F  # noqa: N812
import torchvision
from lerobot.policies.act.modeling_act import ACTSinusoidalPositionEmbedding2d
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE
from torch import Tensor, nn
from torchvision.ops.misc import FrozenBatchNorm2d

from .configuration_discrete import DiscreteConfig
from .inference_cache import weights_key

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def resize_images(images: Tensor, size: tuple[int, int]) -> Tensor:
    """(N, 3, H, W) in [0, 1] -> (N, 3, *size), antialiased bilinear; the one resize training data and eval frames
    both go through."""
    if tuple(images.shape[-2:]) == tuple(size):
        return images
    return F.interpolate(images, size=tuple(size), mode="bilinear", antialias=True)


def _require(batch: dict[str, Tensor], key: str) -> Tensor:
    if key not in batch:
        given = sorted(k for k in batch if k.startswith("observation."))
        where = f" (episodes {batch['episode_index'].tolist()})" if "episode_index" in batch else ""
        raise KeyError(
            f"Input '{key}' the policy was configured with is missing from the batch{where}; it has {given}."
        )
    return batch[key]


class FiLM(nn.Module):
    """Feature-wise linear modulation `(1 + γ(l)) · x + β(l)` (Perez et al. 2018; RT-1 style).

    γ and β are zero-initialised, so at initialisation the layer is the identity and a pretrained backbone
    computes exactly its pretrained features.
    """

    def __init__(self, cond_dim: int, num_channels: int):
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * num_channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """x: (B, C, H, W), cond: (B, cond_dim) -> (B, C, H, W)."""
        gamma, beta = self.proj(cond)[:, :, None, None].chunk(2, dim=1)
        return (1.0 + gamma) * x + beta


def _replace_batchnorm(module: nn.Module, pretrained: bool) -> nn.Module:
    """BatchNorm is unreliable at robot-learning batch sizes: freeze it for pretrained weights (as ACT does),
    use GroupNorm from random init (as Diffusion Policy does)."""
    for name, child in module.named_children():
        if isinstance(child, nn.BatchNorm2d):
            c = child.num_features
            if pretrained:
                frozen = FrozenBatchNorm2d(c, eps=child.eps)
                frozen.weight.copy_(child.weight.detach())
                frozen.bias.copy_(child.bias.detach())
                frozen.running_mean.copy_(child.running_mean)
                frozen.running_var.copy_(child.running_var)
                setattr(module, name, frozen)
            else:
                groups = next(g for g in range(max(1, c // 16), 0, -1) if c % g == 0)
                setattr(module, name, nn.GroupNorm(groups, c))
        else:
            _replace_batchnorm(child, pretrained)
    return module


def _conv_with_frozen_batchnorm(conv: nn.Conv2d, norm: FrozenBatchNorm2d) -> nn.Conv2d:
    """The one convolution `norm(conv(x))` is: weight `W * s`, bias `(c - mean) * s + beta`,
    `s = gamma / sqrt(var + eps)`."""
    scale = norm.weight * (norm.running_var + norm.eps).rsqrt()
    folded = nn.Conv2d(
        conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding, conv.dilation,
        conv.groups, bias=True, padding_mode=conv.padding_mode, device=conv.weight.device, dtype=conv.weight.dtype,
    )  # fmt: skip
    conv_bias = conv.bias if conv.bias is not None else torch.zeros_like(scale)
    with torch.no_grad():
        folded.weight.copy_(conv.weight * scale.view(-1, 1, 1, 1))
        folded.bias.copy_((conv_bias - norm.running_mean) * scale + norm.bias)
    return folded.requires_grad_(False)


def fold_frozen_batchnorm_(module: nn.Module) -> nn.Module:
    """Folds every `FrozenBatchNorm2d` into the convolution that feeds it, in place (the norm becomes the identity);
    same outputs to float rounding. Returns `module`.

    The pairs torchvision builds: consecutive children of an `nn.Sequential` (EfficientNet's
    `Conv2dNormActivation`, ResNet's stem and downsample) and a ResNet block's `convN` / `bnN`.
    """
    for parent in list(module.modules()):
        names = list(parent._modules)
        for i, name in enumerate(names):
            norm = parent._modules[name]
            if not isinstance(norm, FrozenBatchNorm2d):
                continue
            if isinstance(parent, nn.Sequential):
                conv_name = names[i - 1] if i > 0 else None
            else:
                conv_name = "conv" + name[2:] if name.startswith("bn") else None
            conv = parent._modules.get(conv_name) if conv_name is not None else None
            if isinstance(conv, nn.Conv2d):
                setattr(parent, conv_name, _conv_with_frozen_batchnorm(conv, norm))
                setattr(parent, name, nn.Identity())
    return module


def _out_channels(stage: nn.Module) -> int:
    return [m for m in stage.modules() if isinstance(m, nn.Conv2d)][-1].out_channels


class FiLMVisionBackbone(nn.Module):
    """A torchvision EfficientNet/ResNet whose stages are each followed by a FiLM layer on the instruction.

    With pretrained weights (frozen batch norms), an eval-mode forward without autograd (`select_action`) runs a
    copy with every norm folded into its convolution (`fold_frozen_batchnorm_`), made once and remade when any
    weight changes (an optimizer step or `load_state_dict` bumps its version; a move changes its storage). Why: a
    frozen norm is a per-channel affine map that costs a full pass over every activation (EfficientNet-B3, two
    224 x 224 cameras: about a quarter of the backbone's time). The copy holds a second set of backbone weights.
    """

    def __init__(self, name: str, weights: str | None, cond_dim: int | None):
        super().__init__()
        model = torchvision.models.get_model(name, weights=weights)
        _replace_batchnorm(model, pretrained=weights is not None)
        if name.startswith("efficientnet"):
            self.stem = model.features[0]
            stages = list(model.features[1:-1])
            self.head = model.features[-1]
        else:
            self.stem = nn.Sequential(model.conv1, model.bn1, model.relu, model.maxpool)
            stages = [model.layer1, model.layer2, model.layer3, model.layer4]
            self.head = nn.Identity()
        self.stages = nn.ModuleList(stages)
        self.films = (
            nn.ModuleList(FiLM(cond_dim, _out_channels(s)) for s in stages) if cond_dim is not None else None
        )
        self.out_channels = _out_channels(self.head if name.startswith("efficientnet") else stages[-1])
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.has_frozen_batchnorm = any(isinstance(m, FrozenBatchNorm2d) for m in self.modules())
        self._folded: tuple[tuple, FiLMVisionBackbone] | None = None  # (weights_key, folded copy); not a submodule
        # Walking the module tree once per call costs ~1 ms at batch 1; its modules are fixed after construction.
        self._own_modules = list(self.modules())

    def forward(self, images: Tensor, cond: Tensor | None) -> Tensor:
        """images: (N, 3, H, W) in [0, 1]; cond: (N, cond_dim) or None -> (N, out_channels, h, w)."""
        if self.has_frozen_batchnorm and not self.training and not torch.is_grad_enabled():
            return self.folded_copy().extract(images, cond)
        return self.extract(images, cond)

    def folded_copy(self) -> FiLMVisionBackbone:
        """This backbone with its frozen norms folded into its convolutions, remade when a weight has changed."""
        tensors = (t for m in self._own_modules for d in (m._parameters, m._buffers) for t in d.values())
        key = weights_key(t for t in tensors if t is not None)
        if self._folded is None or self._folded[0] != key:
            self._folded = None  # not deep-copied into the copy
            folded = fold_frozen_batchnorm_(copy.deepcopy(self)).eval().requires_grad_(False)
            folded.has_frozen_batchnorm = False
            self._folded = (key, folded)
        return self._folded[1]

    def extract(self, images: Tensor, cond: Tensor | None) -> Tensor:
        """The feature maps: images (N, 3, H, W) in [0, 1]; cond (N, cond_dim) or None -> (N, out_channels, h, w)."""
        # oneDNN's CPU convolutions run faster on channels-last (NHWC) activations (EfficientNet-B3 at 224 x 224,
        # batch 1: 56 -> 50 ms) and give the same features. Only the activations: safetensors saves contiguous
        # weights only, so the parameters keep the default layout.
        images = images.contiguous(memory_format=torch.channels_last)
        x = self.stem((images - self.mean) / self.std)
        for i, stage in enumerate(self.stages):
            x = stage(x)
            if self.films is not None:
                x = self.films[i](x, cond)
        return self.head(x)


@dataclass
class ObservationTokens:
    """What the observation encoder gives the rest of the model.

    tokens: (B, n_obs_tokens, hidden_dim) — language, proprioception, environment state and image tokens, with
        their positional/type embeddings added; the memory the VQ-VAE decoder attends to.
    vector_features: (B, n_vector, hidden_dim) — language, proprioception and environment-state features, without
        the type embeddings.
    image_maps: one (B, hidden_dim, h, w) projected feature map per camera (sorted keys), without positions.
    The denoiser's condition is made of the last two (`latent_diffusion.DenoiserCondition`).
    """

    tokens: Tensor
    vector_features: Tensor
    image_maps: list[Tensor]


class ObservationEncoder(nn.Module):
    """Encodes cameras, proprioception, environment state and the instruction embedding into tokens."""

    def __init__(self, config: DiscreteConfig, text_embed_dim: int | None):
        super().__init__()
        self.config = config
        d = config.hidden_dim
        self.camera_keys = sorted(config.image_features)
        self.language_proj = nn.Linear(text_embed_dim, d) if text_embed_dim is not None else None
        film_dim = d if (config.use_film and self.language_proj is not None) else None

        n_backbones = 1 if config.share_camera_backbone else len(self.camera_keys)
        self.backbones = nn.ModuleList(
            FiLMVisionBackbone(config.vision_backbone, config.pretrained_backbone_weights, film_dim)
            for _ in range(n_backbones if self.camera_keys else 0)
        )
        if self.camera_keys:
            self.image_proj = nn.Conv2d(self.backbones[0].out_channels, d, kernel_size=1)
            self.image_pos = ACTSinusoidalPositionEmbedding2d(d // 2)
            self.camera_embed = nn.Parameter(torch.zeros(len(self.camera_keys), d))

        state_ft, env_ft = config.robot_state_feature, config.env_state_feature
        self.state_mlp = self._mlp(state_ft.shape[0], d) if state_ft is not None else None
        self.env_state_mlp = self._mlp(env_ft.shape[0], d) if env_ft is not None else None
        n_vector_tokens = sum(m is not None for m in (self.language_proj, self.state_mlp, self.env_state_mlp))
        self.vector_type_embed = nn.Parameter(torch.zeros(max(n_vector_tokens, 1), d))
        nn.init.normal_(self.vector_type_embed, std=0.02)
        self.n_vector = n_vector_tokens

    @torch.no_grad()
    def image_map_sizes(self) -> list[tuple[int, int]]:
        """(h, w) of each camera's feature map at the size it is fed, found by running the backbone once on zeros
        per distinct input size."""
        if not self.camera_keys:
            return []
        given = self.config.resize_images_to
        inputs = [tuple(given or self.config.image_features[k].shape[1:]) for k in self.camera_keys]
        backbone = self.backbones[0]
        device = backbone.mean.device
        cond = torch.zeros(1, backbone.films[0].proj.in_features, device=device) if backbone.films else None
        was_training = backbone.training
        backbone.eval()
        zeros = {hw: torch.zeros(1, 3, *hw, device=device) for hw in set(inputs)}
        sizes = {hw: tuple(backbone.extract(x, cond).shape[-2:]) for hw, x in zeros.items()}
        backbone.train(was_training)
        return [sizes[hw] for hw in inputs]

    @staticmethod
    def _mlp(in_dim: int, out_dim: int) -> nn.Sequential:
        return nn.Sequential(nn.Linear(in_dim, out_dim), nn.GELU(), nn.Linear(out_dim, out_dim))

    def _prepare_images(self, batch: dict[str, Tensor]) -> Tensor:
        """Stacks the cameras into (n_cams, B, 3, H, W), resized to `resize_images_to` when set."""
        images = []
        for key in self.camera_keys:
            img = _require(batch, key)
            if self.config.resize_images_to is not None:
                img = resize_images(img, tuple(self.config.resize_images_to))
            elif tuple(img.shape[1:]) != tuple(self.config.image_features[key].shape):
                # Another size would silently change the number of image tokens the decoder was trained on.
                raise ValueError(
                    f"Camera '{key}' gives images of shape {tuple(img.shape[1:])}, but the policy was trained on "
                    f"{tuple(self.config.image_features[key].shape)}. Render at the training size, or train with "
                    "--policy.resize_images_to='[H, W]' so every input is resized."
                )
            images.append(img)
        return torch.stack(images)

    def forward(self, batch: dict[str, Tensor], text_embedding: Tensor | None) -> ObservationTokens:
        """batch: normalized observations; text_embedding: (B, text_embed_dim) or None."""
        vector_tokens = []
        if self.language_proj is not None:
            if text_embedding is None:
                raise ValueError("This policy is language-conditioned but got no instruction embedding.")
            vector_tokens.append(self.language_proj(text_embedding))
        if self.state_mlp is not None:
            vector_tokens.append(self.state_mlp(_require(batch, OBS_STATE)))
        if self.env_state_mlp is not None:
            vector_tokens.append(self.env_state_mlp(_require(batch, OBS_ENV_STATE)))
        lang = vector_tokens[0] if self.language_proj is not None else None
        tokens = [t + self.vector_type_embed[i] for i, t in enumerate(vector_tokens)]
        tokens = [t.unsqueeze(1) for t in tokens]

        image_maps = []
        if self.camera_keys:
            images = self._prepare_images(batch)  # (n_cams, B, 3, H, W)
            n_cams, b = images.shape[:2]
            if len(self.backbones) == 1:
                cond = lang.repeat(n_cams, 1) if lang is not None else None
                feats = self.backbones[0](images.flatten(0, 1), cond)
                feats = feats.unflatten(0, (n_cams, b))
            else:
                feats = torch.stack([bb(images[i], lang) for i, bb in enumerate(self.backbones)])
            for i in range(n_cams):
                f = self.image_proj(feats[i])  # (B, d, h, w)
                image_maps.append(f)
                f = f + self.image_pos(f) + self.camera_embed[i][None, :, None, None]
                tokens.append(f.flatten(2).transpose(1, 2))
        tokens = torch.cat(tokens, dim=1)
        vector_features = (
            torch.stack(vector_tokens, dim=1) if vector_tokens else tokens.new_zeros(len(tokens), 0, tokens.shape[-1])
        )
        return ObservationTokens(tokens, vector_features, image_maps)

