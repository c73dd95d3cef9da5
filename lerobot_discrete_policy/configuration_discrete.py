"""Configuration of Discrete Policy (Wu, Zhu et al., ICRA 2025) for LeRobot."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamWConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from .checkpoints import CHECKPOINT_FORMAT
from .schedulers import STAGE1_LR_DECAYS, DiscreteTwoStageSchedulerConfig

TRAINING_STAGES = ("both", "vqvae", "diffusion")
UNSEEN_INSTRUCTION_MODES = ("warn", "error")
DENOISER_IMAGE_CONDITIONS = ("mean", "flatten")
DDIM_TIMESTEP_SPACINGS = ("leading", "trailing", "linspace")
VISION_BACKBONES = (
    "efficientnet_b0",
    "efficientnet_b1",
    "efficientnet_b2",
    "efficientnet_b3",
    "efficientnet_b4",
    "resnet18",
    "resnet34",
    "resnet50",
)


@PreTrainedConfig.register_subclass("discrete")
@dataclass
class DiscreteConfig(PreTrainedConfig):
    """Configuration for `DiscretePolicy`. Defaults are the paper's (its §Network Architecture and Table 5).

    Inputs / outputs:
        n_obs_steps: Observation steps given to the policy. Discrete Policy conditions on the current step only.
        chunk_size: Action chunk length `h` the VQ-VAE encodes and the decoder predicts (paper ablation: 16/32,
            best 32).
        n_action_steps: Actions of each predicted chunk executed before predicting again (`<= chunk_size`).
        temporal_ensemble_coeff: None (default: execute `n_action_steps` of each chunk) or ACT's temporal
            ensembling (Zhao et al. 2023, Algorithm 2; LeRobot's `ACTTemporalEnsembler`): predict a chunk at every
            step and execute the weighted mean of every chunk's action for the current step, weight
            `exp(-coeff * i)` with `i = 0` the oldest chunk (ACT's value: 0.01). Needs `n_action_steps = 1`.
            Not part of Discrete Policy; an inference-time option (a chunk per step costs `n_action_steps` times the
            compute of the default).
        normalization_mapping: Feature type -> normalization mode. Images stay in [0, 1] (IDENTITY) because the
            vision backbone applies its own ImageNet normalization; state and action are standardized.

    Observation encoders (paper §Network Architecture):
        vision_backbone: torchvision backbone for every camera: `efficientnet_b0..b4` or `resnet18/34/50`.
            Paper: EfficientNet-B3.
        pretrained_backbone_weights: torchvision weights name (e.g. `EfficientNet_B3_Weights.IMAGENET1K_V1`), or
            None for random init (the only option on machines that cannot download).
        use_film: Condition the vision backbone on the instruction with FiLM after every stage (RT-1 style,
            zero-initialised so the backbone starts as the pretrained one).
        share_camera_backbone: One backbone for all cameras (False: one backbone per camera).
        resize_images_to: `[H, W]` every camera is resized to before the backbone, or None to keep the dataset's
            size (then all cameras must have the same shape). Also makes a policy trained at one resolution run on
            an env rendering another.
        use_language: Condition on the instruction (`task`). Needs `text_encoder_name`.
        text_encoder_name: Hugging Face model id or local directory of the pretrained text encoder and its
            tokenizer. Paper: DistilBERT.
        tokenizer_max_length: Token budget for an instruction (longer ones are truncated).
        hidden_dim: Width of every token the transformers see (paper: 512); the proprioception MLP maps to it.
        n_heads: Attention heads of the VQ-VAE transformers.
        dim_feedforward: Feed-forward width of the transformer layers.
        dropout: Dropout in the transformer layers.
        unseen_instruction: What inference does with an instruction that was not among the training dataset's
            tasks: `warn` (log it once and act on its embedding, e.g. for composed instructions) or `error`.

    Action VQ-VAE (stage 1):
        n_encoder_layers: Layers of the transformer encoder `E(a, m)` (paper: 4).
        n_decoder_layers: Layers of the transformer decoder `D(z_e, l, o)` (paper: 7).
        n_latent: Latent embeddings per chunk (paper ablation 1/8/16, best 8).
        latent_dim: Dimension `f` of each latent embedding and code (paper ablation 32/64/128, best 128).
        codebook_size: Codebook categories `c` (paper ablation 256/512/1024, best 1024).
        vq_beta: `β` weighting both the codebook and the commitment term of the VQ loss (paper: 1.0).
        codebook_data_init: Initialise the codebook from encoder outputs of the first training batch (the paper is
            silent; without it the codebook collapsed to a single code here).
        dead_code_threshold: Restart a code whose moving-average use per batch (decay 0.99) falls below this onto
            a random encoder output of the batch; 0 disables restarts.

    Latent diffusion model (stage 2):
        separate_denoiser_encoder: False: the denoiser is conditioned on the frozen stage-1 observation encoder
            (no image backbone to train in stage 2, features are those the decoder reads). True: the denoiser gets
            its own observation encoder, a copy of the stage-1 one taken at the first stage-2 step and fine-tuned
            with the denoiser at the stage-1 learning rates (`optimizer_lr`, `optimizer_lr_backbone` for a
            pretrained backbone) unless `optimizer_lr_denoiser_encoder` is set; the decoder keeps reading the
            frozen original. Costs a second encoder pass per chunk at inference.
        finetune_decoder_on_samples: Stage 2 also fine-tunes a copy of the VQ-VAE decoder (taken at the first
            stage-2 step, at `optimizer_lr`) on the codes the denoiser itself samples for each training frame
            (`num_inference_steps` DDIM steps from noise, as at inference, snapped to the codebook; no gradient
            into the denoiser), beside the chunk's own codes; inference decodes with the copy. The paper freezes
            the decoder in stage 2, so the decoder only ever saw the encoder's codes of the demonstrated chunk,
            while at inference it decodes the denoiser's, which differ on some chunks: this teaches it to turn
            those into the demonstrated chunk too, reading the observation it is given. Each stage-2 step also
            samples and runs the decoder forward and backward on twice the batch (BENCHMARKS.md: the `_ftdec`
            rows' training time); inference costs the same. Not with `denoiser_start_step` (the stages must not
            overlap). Not in the paper.
        denoiser_image_condition: How each camera enters the denoiser's condition vector (the paper is silent).
            `mean`: its feature map averaged over positions, one `hidden_dim` vector (what the VQ-VAE decoder's
            attention sees position by position, the denoiser sees only as an average). `flatten`: the whole
            `(hidden_dim, h, w)` map flattened and projected to `hidden_dim` by a linear layer trained in stage 2
            with the denoiser, so it keeps where things are in the image; `h * w * hidden_dim**2` weights per
            camera (Tier V's 2 x 2 maps: 65 k at hidden 128; the paper size's 7 x 7: 12.8 M at hidden 512).
        unet_down_dims: Channels of each level of the 1-D conditional UNet over the `n_latent` tokens. A level
            halves the token axis only while its length is even, so any `n_latent` works.
        unet_kernel_size: Convolution kernel size of the UNet.
        unet_n_groups: GroupNorm groups of the UNet blocks (divides every `unet_down_dims` entry).
        diffusion_step_embed_dim: Width of the sinusoidal diffusion-step embedding.
        use_film_scale_modulation: FiLM in the UNet modulates scale and bias (False: bias only).
        num_train_timesteps: DDIM training timesteps.
        num_inference_steps: DDIM denoising steps per predicted chunk.
        ddim_timestep_spacing: Which training timesteps the `num_inference_steps` DDIM steps visit (diffusers'
            `timestep_spacing`). `leading` (diffusers' default): 90, 80, ..., 0 for 10 of 100, so the first step
            reads pure noise as if it were timestep 90, which still holds some signal (Lin et al. 2024, "Common
            Diffusion Noise Schedules and Sample Steps are Flawed"). `trailing`: 99, 89, ..., 9, the first step at
            the last training timestep, where training saw pure noise; `linspace`: evenly from 99 to 0. An
            inference setting: `lerobot-eval --policy.ddim_timestep_spacing=trailing` on any checkpoint. Pair
            `trailing` with `prediction_type=sample`: an `epsilon` denoiser's first step then divides by a signal
            level of almost 0 (BENCHMARKS.md's stage-2 probe: z_h std in the hundreds, codes 0.2 % right).
        int8_inference: Run the denoiser's convolutions in int8 at inference on CPU (weights quantized per output
            channel once and cached until they change, activations per call; `lerobot-eval
            --policy.int8_inference=true` on any checkpoint). Training, other devices and the other components keep
            float32; the snap to the codebook absorbs the rounding (BENCHMARKS.md: speed, and success of the same
            checkpoints with and without).
        beta_schedule, beta_start, beta_end: DDIM noise schedule.
        prediction_type: `epsilon` (the paper's objective) or `sample`.
        denoiser_ema: Keep an exponential moving average of the stage-2 weights (denoiser, its condition and its
            own observation encoder) and predict with it, as Diffusion Policy does; the paper is silent, so off by
            default. Its copy is saved in the checkpoint next to the live weights, which training resumes from.
        denoiser_ema_power, denoiser_ema_max_decay: Its decay at the (n+1)-th stage-2 step,
            `min(max_decay, 1 - (1 + n) ** -power)` (diffusers' `EMAModel` warm-up, Diffusion Policy's 0.75 and
            0.9999): the average starts at the first stage-2 weights and its horizon grows with training.

    Two-stage training:
        training_stage: `both`: one `lerobot-train` run, the first `vqvae_steps` optimizer steps train the VQ-VAE
            and observation encoders, the rest the latent diffusion model with them frozen. `vqvae`: stage 1 only.
            `diffusion`: stage 2 only, starting from a stage-1 checkpoint given with `--policy.path`.
        vqvae_steps: Stage-1 optimizer steps when `training_stage=both`. Stage 2 must start before `--steps`
            (`lerobot-train` refuses a run whose latent diffusion model would never train); the default 20 000
            is for LeRobot's 100 000 steps.
        denoiser_start_step: With `training_stage=both`, the optimizer step at which the latent diffusion model
            starts training, or None for `vqvae_steps` (the paper: stage 2 starts when stage 1 ends). An earlier
            step makes the stages overlap: up to `vqvae_steps` one step trains both, the denoiser on the VQ-VAE's
            current codes (no gradient into the VQ-VAE), conditioned on the stage-1 observation encoder, which its
            loss then trains too (what the denoiser must tell apart, the encoder must see, not only what the
            decoder needs beside the codes), or with `separate_denoiser_encoder` on its own copy taken at this
            step. `vqvae_steps` equal to `--steps` keeps stage 1 training to the end. Not in the paper.
        optimizer_lr: Peak learning rate of both stages.
        optimizer_lr_diffusion: Peak learning rate of the latent diffusion model in stage 2, or None for
            `optimizer_lr` (short CPU runs learn the denoiser faster with a higher one).
        optimizer_lr_backbone: Learning rate of pretrained vision backbone(s) (lower, as ACT does, to keep the
            pretrained features). A randomly initialised backbone (`pretrained_backbone_weights=None`) has nothing
            to keep and trains at `optimizer_lr`.
        optimizer_lr_denoiser_encoder: Peak learning rate of the denoiser's own observation encoder (backbone
            included) in stage 2 when `separate_denoiser_encoder=True`, or None for the stage-1 learning rates.
        optimizer_weight_decay: AdamW weight decay.
        optimizer_grad_clip_norm: Gradient clipping norm.
        scheduler_warmup_steps: Linear warm-up at the start of each stage; stage 1 then follows
            `scheduler_stage1_decay`, stage 2 decays with a cosine.
        scheduler_stage1_decay: `constant` (stage 1 ends at its peak learning rate, so the frozen VQ-VAE and
            encoders are the last step's weights) or `cosine` (decays to 0 by the end of stage 1, as stage 2 does).

    Checkpoints:
        checkpoint_format: Layout version of this plugin's checkpoints, written into every config.json; a config
            or weights file of another version is refused at load. Not a setting: leave it at its default.
    """

    n_obs_steps: int = 1
    chunk_size: int = 32
    n_action_steps: int = 16
    temporal_ensemble_coeff: float | None = None

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    # Observation encoders.
    vision_backbone: str = "efficientnet_b3"
    pretrained_backbone_weights: str | None = "EfficientNet_B3_Weights.IMAGENET1K_V1"
    use_film: bool = True
    share_camera_backbone: bool = True
    resize_images_to: list[int] | None = None
    use_language: bool = True
    text_encoder_name: str = "distilbert-base-uncased"
    tokenizer_max_length: int = 48
    hidden_dim: int = 512
    n_heads: int = 8
    dim_feedforward: int = 2048
    dropout: float = 0.1
    unseen_instruction: str = "warn"

    # Action VQ-VAE.
    n_encoder_layers: int = 4
    n_decoder_layers: int = 7
    n_latent: int = 8
    latent_dim: int = 128
    codebook_size: int = 1024
    vq_beta: float = 1.0
    codebook_data_init: bool = True
    dead_code_threshold: float = 0.05

    # Latent diffusion model.
    separate_denoiser_encoder: bool = False
    finetune_decoder_on_samples: bool = False
    denoiser_image_condition: str = "mean"
    unet_down_dims: list[int] = field(default_factory=lambda: [256, 512, 1024])
    unet_kernel_size: int = 3
    unet_n_groups: int = 8
    diffusion_step_embed_dim: int = 128
    use_film_scale_modulation: bool = True
    num_train_timesteps: int = 100
    num_inference_steps: int = 10
    ddim_timestep_spacing: str = "leading"
    int8_inference: bool = False
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 0.0001
    beta_end: float = 0.02
    prediction_type: str = "epsilon"
    denoiser_ema: bool = False
    denoiser_ema_power: float = 0.75
    denoiser_ema_max_decay: float = 0.9999

    # Two-stage training.
    training_stage: str = "both"
    vqvae_steps: int = 20_000
    denoiser_start_step: int | None = None
    optimizer_lr: float = 1e-4
    optimizer_lr_diffusion: float | None = None
    optimizer_lr_backbone: float = 1e-5
    optimizer_lr_denoiser_encoder: float | None = None
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0
    scheduler_warmup_steps: int = 500
    scheduler_stage1_decay: str = "constant"
    checkpoint_format: int = CHECKPOINT_FORMAT

    def __post_init__(self):
        super().__post_init__()
        if self.checkpoint_format != CHECKPOINT_FORMAT:
            raise ValueError(
                f"checkpoint_format={self.checkpoint_format}: this config was written by an incompatible version "
                f"of lerobot_policy_discrete; this version reads checkpoint_format={CHECKPOINT_FORMAT}."
            )
        if self.unseen_instruction not in UNSEEN_INSTRUCTION_MODES:
            raise ValueError(
                f"unseen_instruction={self.unseen_instruction!r} must be one of {UNSEEN_INSTRUCTION_MODES}."
            )
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"n_action_steps={self.n_action_steps} must be in [1, chunk_size={self.chunk_size}]: the policy "
                "executes actions from one predicted chunk of `chunk_size` actions."
            )
        if self.temporal_ensemble_coeff is not None and self.n_action_steps != 1:
            raise ValueError(
                f"temporal_ensemble_coeff={self.temporal_ensemble_coeff} predicts a chunk at every step and needs "
                f"n_action_steps=1, got n_action_steps={self.n_action_steps}."
            )
        if self.denoiser_image_condition not in DENOISER_IMAGE_CONDITIONS:
            raise ValueError(
                f"denoiser_image_condition={self.denoiser_image_condition!r} must be one of "
                f"{DENOISER_IMAGE_CONDITIONS}."
            )
        if self.optimizer_lr_denoiser_encoder is not None and not self.separate_denoiser_encoder:
            raise ValueError(
                f"optimizer_lr_denoiser_encoder={self.optimizer_lr_denoiser_encoder} sets the learning rate of the "
                "denoiser's own observation encoder, which exists only with separate_denoiser_encoder=True."
            )
        if self.scheduler_stage1_decay not in STAGE1_LR_DECAYS:
            raise ValueError(
                f"scheduler_stage1_decay={self.scheduler_stage1_decay!r} must be one of {STAGE1_LR_DECAYS}."
            )
        if self.denoiser_ema_power <= 0 or not 0 <= self.denoiser_ema_max_decay < 1:
            raise ValueError(
                f"denoiser_ema_power={self.denoiser_ema_power} must be > 0 and denoiser_ema_max_decay="
                f"{self.denoiser_ema_max_decay} in [0, 1)."
            )
        if self.n_obs_steps != 1:
            raise ValueError(f"n_obs_steps={self.n_obs_steps}: Discrete Policy conditions on the current step; use 1.")
        if self.vision_backbone not in VISION_BACKBONES:
            raise ValueError(f"vision_backbone={self.vision_backbone!r} must be one of {VISION_BACKBONES}.")
        if self.training_stage not in TRAINING_STAGES:
            raise ValueError(f"training_stage={self.training_stage!r} must be one of {TRAINING_STAGES}.")
        if self.training_stage == "both" and self.vqvae_steps < 1:
            raise ValueError(f"vqvae_steps={self.vqvae_steps}: training_stage='both' needs at least one stage-1 step.")
        if self.denoiser_start_step is not None and (
            self.training_stage != "both" or not 0 <= self.denoiser_start_step <= self.vqvae_steps
        ):
            raise ValueError(
                f"denoiser_start_step={self.denoiser_start_step} must be in [0, vqvae_steps={self.vqvae_steps}] "
                f"and needs training_stage='both' (got {self.training_stage!r})."
            )
        if self.finetune_decoder_on_samples and self.denoiser_start_step is not None:
            raise ValueError(
                f"finetune_decoder_on_samples=True with denoiser_start_step={self.denoiser_start_step}: the "
                "decoder's stage-2 copy is taken when stage 1 has ended, so the stages must not overlap "
                "(denoiser_start_step=None)."
            )
        for name in ("n_latent", "latent_dim", "chunk_size", "hidden_dim", "n_encoder_layers", "n_decoder_layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)} must be >= 1.")
        if self.codebook_size < 2:
            raise ValueError(
                f"codebook_size={self.codebook_size}: a codebook of fewer than 2 codes cannot encode different "
                "action modes (paper: 256/512/1024)."
            )
        if self.dead_code_threshold < 0:
            raise ValueError(f"dead_code_threshold={self.dead_code_threshold} must be >= 0 (0 disables restarts).")
        if self.hidden_dim % self.n_heads != 0:
            raise ValueError(f"hidden_dim={self.hidden_dim} must be divisible by n_heads={self.n_heads}.")
        if self.hidden_dim % 2 != 0:
            raise ValueError(f"hidden_dim={self.hidden_dim} must be even (2-D sinusoidal image positions).")
        if not self.unet_down_dims or any(d % self.unet_n_groups for d in self.unet_down_dims):
            raise ValueError(
                f"unet_down_dims={self.unet_down_dims} must be non-empty and every entry divisible by "
                f"unet_n_groups={self.unet_n_groups}."
            )
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ValueError(
                f"num_inference_steps={self.num_inference_steps} must be in [1, num_train_timesteps="
                f"{self.num_train_timesteps}]."
            )
        if self.ddim_timestep_spacing not in DDIM_TIMESTEP_SPACINGS:
            raise ValueError(
                f"ddim_timestep_spacing={self.ddim_timestep_spacing!r} must be one of {DDIM_TIMESTEP_SPACINGS}."
            )
        if self.prediction_type not in ("epsilon", "sample"):
            raise ValueError(f"prediction_type={self.prediction_type!r} must be 'epsilon' or 'sample'.")
        if self.resize_images_to is not None and (
            len(self.resize_images_to) != 2 or min(self.resize_images_to) < 32
        ):
            raise ValueError(f"resize_images_to={self.resize_images_to} must be [H, W] with H, W >= 32.")
        if self.use_language:
            self._check_text_encoder_source()

    def _check_text_encoder_source(self) -> None:
        """A path-like `text_encoder_name` must exist: a typo must not surface as a Hub lookup error."""
        name = self.text_encoder_name
        looks_local = name.startswith(("/", "./", "../", "~")) or Path(name).exists()
        if looks_local and not (Path(name).expanduser() / "config.json").is_file():
            raise FileNotFoundError(
                f"text_encoder_name={name!r} is a path but holds no Hugging Face model (no config.json there). "
                "Give a local model directory with its tokenizer, or a Hub id such as 'distilbert-base-uncased'."
            )

    # LeRobot hooks --------------------------------------------------------------------------------------------

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> DiscreteTwoStageSchedulerConfig:
        return DiscreteTwoStageSchedulerConfig(
            num_warmup_steps=self.scheduler_warmup_steps,
            training_stage=self.training_stage,
            vqvae_steps=self.vqvae_steps,
            stage1_decay=self.scheduler_stage1_decay,
            denoiser_start_step=self.denoiser_start_step,
        )

    def validate_features(self) -> None:
        """Checks the dataset/env features against what the model can take. Called by `DiscretePolicy`."""
        if self.action_feature is None:
            raise ValueError(
                f"Discrete Policy needs an '{ACTION}' output feature; got outputs "
                f"{sorted(self.output_features or {})}."
            )
        if len(self.action_feature.shape) != 1:
            raise ValueError(f"'{ACTION}' must be a vector, got shape {tuple(self.action_feature.shape)}.")
        if not self.image_features and self.robot_state_feature is None and self.env_state_feature is None:
            raise ValueError(
                "Discrete Policy needs at least one input among images ('observation.image(s).*'), "
                f"'{OBS_STATE}' and '{OBS_ENV_STATE}'; got inputs {sorted(self.input_features or {})}."
            )
        shapes = {key: tuple(ft.shape) for key, ft in self.image_features.items()}
        for key, shape in shapes.items():
            if len(shape) != 3 or shape[0] != 3:
                raise ValueError(f"Camera '{key}' must be an RGB image (3, H, W), got shape {shape}.")
        if self.resize_images_to is None and len(set(shapes.values())) > 1:
            raise ValueError(
                f"Cameras have different shapes {shapes}; they are batched through one backbone, so set "
                "--policy.resize_images_to='[H, W]' to bring them to one size."
            )
        for key, ft in self.input_features.items():
            if ft.type in (FeatureType.STATE, FeatureType.ENV) and len(ft.shape) != 1:
                raise ValueError(f"'{key}' must be a vector, got shape {tuple(ft.shape)}.")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
