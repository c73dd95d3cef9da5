"""DiscretePolicy: the LeRobot `PreTrainedPolicy` orchestrating Discrete Policy's components (paper Fig. 2).

Training stage 1: encode the action chunk, quantize it, decode it conditioned on observation + language.
Training stage 2 (VQ-VAE frozen): denoise the chunk's quantized latents conditioned on observation + language.
Inference: noise -> DDIM -> snap every token to its nearest code -> decode.
"""

from __future__ import annotations

import json
import logging
from collections import deque
from pathlib import Path
from typing import Any

import torch
from lerobot.policies.act.modeling_act import ACTTemporalEnsembler
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import (
    ACTION,
    OBS_ENV_STATE,
    OBS_LANGUAGE_ATTENTION_MASK,
    OBS_LANGUAGE_TOKENS,
    OBS_STATE,
)
from lerobot.utils.device_utils import resolve_safetensors_device
from torch import Tensor, nn

from .checkpoints import check_config_format, load_weights, save_weights
from .configuration_discrete import DiscreteConfig
from .datasets import refuse_non_finite
from .denoiser_ema import DenoiserEMA
from .language_encoder import LanguageEncoder
from .latent_diffusion import DenoiserCondition, LatentDiffusion
from .observation_encoder import ObservationEncoder, ObservationTokens
from .schedulers import denoiser_start, stage_of_step, stage_trains
from .vqvae import ActionDecoder, ActionVQVAE, VectorQuantizer, chunk_l1, vq_loss


class DiscretePolicy(PreTrainedPolicy):
    """Discrete Policy (Wu, Zhu et al., ICRA 2025) as a LeRobot policy."""

    config_class = DiscreteConfig
    name = "discrete"

    def __init__(self, config: DiscreteConfig, dataset_meta: Any | None = None, **kwargs):
        """`dataset_meta` (a `LeRobotDatasetMetadata`, given by lerobot-train) is checked for NaN/Inf actions and
        states before any training step, and supplies the training instructions."""
        super().__init__(config)
        config.validate_features()
        self.config = config
        # Instructions of the training dataset(s), saved in the weights' header; inference flags any other.
        self.training_instructions: set[str] = set()
        self._reported_instructions: set[str] = set()
        if dataset_meta is not None:
            refuse_non_finite(dataset_meta, (ACTION, OBS_STATE, OBS_ENV_STATE))
            self.training_instructions |= set(dataset_meta.tasks.index)

        self.language_encoder = LanguageEncoder(config.text_encoder_name) if config.use_language else None
        text_dim = self.language_encoder.embed_dim if self.language_encoder is not None else None
        self.observation_encoder = ObservationEncoder(config, text_dim)
        state_ft = config.robot_state_feature
        self.vqvae = ActionVQVAE(
            config, config.action_feature.shape[0], state_ft.shape[0] if state_ft is not None else None
        )
        self.denoiser_observation_encoder = (
            ObservationEncoder(config, text_dim) if config.separate_denoiser_encoder else None
        )
        self.finetuned_decoder = (
            ActionDecoder(config, config.action_feature.shape[0]) if config.finetune_decoder_on_samples else None
        )
        self.denoiser_condition = DenoiserCondition(
            config, self.observation_encoder.n_vector, self.observation_encoder.image_map_sizes()
        )
        self.latent_diffusion = LatentDiffusion(config, global_cond_dim=self.denoiser_condition.dim)
        self.denoiser_ema = (
            DenoiserEMA(self._stage2_modules(), config.denoiser_ema_power, config.denoiser_ema_max_decay)
            if config.denoiser_ema
            else None
        )

        # Optimizer steps taken so far, and of those how many trained the VQ-VAE. Persisted with the weights so a
        # resumed run, or a stage-2 run started from a stage-1 checkpoint, knows where it is.
        self.register_buffer("optim_step", torch.zeros((), dtype=torch.long))
        self.register_buffer("vqvae_steps_done", torch.zeros((), dtype=torch.long))
        # Base seed of the training randomness (dropout, diffusion noise and timesteps), drawn from the global RNG
        # that lerobot-train seeds with --seed. Each step reseeds from (base, step), so a resumed run replays the
        # uninterrupted one exactly, whatever else consumed the global RNG meanwhile.
        self.register_buffer("rng_seed", torch.randint(0, 2**31, (), dtype=torch.long))
        self.reset()

    # Stage bookkeeping ----------------------------------------------------------------------------------------

    @property
    def stage(self) -> int:
        """1 while the VQ-VAE trains, 2 while the latent diffusion model trains."""
        return stage_of_step(int(self.optim_step), self.config.training_stage, self.config.vqvae_steps)

    @property
    def denoiser_trains(self) -> bool:
        """Whether this step trains the latent diffusion model: in stage 2, and in stage 1 from
        `config.denoiser_start_step` on."""
        c = self.config
        return stage_trains(2, int(self.optim_step), c.training_stage, c.vqvae_steps, c.denoiser_start_step)

    def _denoiser_first_step(self) -> int:
        if self.config.training_stage == "diffusion":  # a stage-2 run from a stage-1 checkpoint
            return int(self.vqvae_steps_done)
        return denoiser_start(self.config.vqvae_steps, self.config.denoiser_start_step)

    def _stage1_modules(self) -> list[nn.Module]:
        return [self.observation_encoder, self.vqvae]

    def _stage2_modules(self) -> nn.ModuleDict:
        """The modules stage 2 trains, by attribute name (a view: the same module objects)."""
        names = ["latent_diffusion", "denoiser_condition"]
        if self.denoiser_observation_encoder is not None:
            names.append("denoiser_observation_encoder")
        if self.finetuned_decoder is not None:
            names.append("finetuned_decoder")
        return nn.ModuleDict({name: getattr(self, name) for name in names})

    def _inference_stage2_modules(self) -> nn.ModuleDict:
        """Stage 2's modules as inference uses them: their EMA once it has averaged a step, else the live ones."""
        if self.denoiser_ema is not None and self.denoiser_ema.ready:
            return self.denoiser_ema.module
        return self._stage2_modules()

    @property
    def inference_decoder(self) -> nn.Module:
        """The decoder inference turns snapped codes into actions with: the stage-2 fine-tuned copy
        (`finetune_decoder_on_samples`, its EMA where there is one), else the VQ-VAE's own."""
        stage2 = self._inference_stage2_modules()
        return stage2["finetuned_decoder"] if "finetuned_decoder" in stage2 else self.vqvae.decoder

    def train(self, mode: bool = True) -> DiscretePolicy:
        super().train(mode)
        if mode and self.stage == 2:
            # Stage 2 keeps the VQ-VAE and its encoders frozen, dropout off, even though lerobot-train calls
            # policy.train() every step.
            for m in self._stage1_modules():
                m.eval()
        return self

    def update(self) -> None:
        """Called by lerobot-train after each optimizer step."""
        was_stage_1 = self.stage == 1
        if was_stage_1:
            self.vqvae_steps_done += 1
        if self.denoiser_ema is not None and self.denoiser_trains:
            self.denoiser_ema.update_parameters(self._stage2_modules())
        self.optim_step += 1
        if was_stage_1 and self.stage == 2:
            h = self.vqvae.quantizer.health()
            logging.info(
                "End of stage 1 (step %d): %d of %d codes in use, perplexity %.1f (histogram: codebook_health.json "
                "next to each checkpoint's weights).",
                int(self.optim_step), h["codes_in_use"], h["codebook_size"], h["perplexity"],
            )

    @staticmethod
    def _split_off_backbone(params: list[nn.Parameter], encoder: nn.Module) -> tuple[list, list]:
        """`params` split into (not in `encoder.backbones`, in it), keeping order."""
        backbone = {id(p) for p in encoder.backbones.parameters()}
        return [p for p in params if id(p) not in backbone], [p for p in params if id(p) in backbone]

    def get_optim_params(self) -> list[dict]:
        """Param groups tagged with their training stage for the `discrete_two_stage` LR schedule."""
        stage1 = [p for m in self._stage1_modules() for p in m.parameters()]
        stage2 = list(self.latent_diffusion.parameters()) + list(self.denoiser_condition.parameters())
        pretrained = self.config.pretrained_backbone_weights is not None
        backbone_lr = self.config.optimizer_lr_backbone if pretrained else self.config.optimizer_lr
        stage1_rest, stage1_backbone = self._split_off_backbone(stage1, self.observation_encoder)
        groups = [
            {"params": stage1_rest, "stage": 1},
            {"params": stage1_backbone, "stage": 1, "lr": backbone_lr},
            {"params": stage2, "stage": 2, "lr": self.config.optimizer_lr_diffusion or self.config.optimizer_lr},
        ]
        if self.denoiser_observation_encoder is not None:
            # A copy of the trained stage-1 encoder is fine-tuned: by default at the stage-1 learning rates rather
            # than the denoiser's (higher on the CPU presets), which on Tier V cost 7 points (BENCHMARKS.md).
            own_lr = self.config.optimizer_lr_denoiser_encoder
            own_rest, own_backbone = self._split_off_backbone(
                list(self.denoiser_observation_encoder.parameters()), self.denoiser_observation_encoder
            )
            groups += [
                {"params": own_rest, "stage": 2, "lr": own_lr or self.config.optimizer_lr},
                {"params": own_backbone, "stage": 2, "lr": own_lr or backbone_lr},
            ]
        if self.finetuned_decoder is not None:
            groups.append({"params": list(self.finetuned_decoder.parameters()), "stage": 2})
        return [g for g in groups if g["params"]]

    # Encoders -------------------------------------------------------------------------------------------------

    def _text_embedding(self, batch: dict[str, Tensor]) -> Tensor | None:
        if self.language_encoder is None:
            return None
        if OBS_LANGUAGE_TOKENS not in batch:
            raise KeyError(
                f"DiscretePolicy is language-conditioned (use_language=True) but the batch has no "
                f"'{OBS_LANGUAGE_TOKENS}': the instruction ('task') must pass through the policy's preprocessor."
            )
        return self.language_encoder(batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK])

    def _encode_observation(
        self, batch: dict[str, Tensor], text: Tensor | None
    ) -> tuple[ObservationTokens, Tensor]:
        """-> (tokens for the VQ-VAE decoder, conditioning vector (B, cond_dim) for the denoiser), at inference."""
        obs = self.observation_encoder(batch, text)
        stage2 = self._inference_stage2_modules()
        if "denoiser_observation_encoder" not in stage2:
            return obs, stage2["denoiser_condition"](obs)
        return obs, stage2["denoiser_condition"](stage2["denoiser_observation_encoder"](batch, text))

    # Training -------------------------------------------------------------------------------------------------

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """One training step's loss for the current stage, and its numbers for LeRobot's log."""
        device = batch[ACTION].device
        rank = torch.distributed.get_rank() if torch.distributed.is_initialized() else 0
        with torch.random.fork_rng(devices=[device] if device.type == "cuda" else [], device_type=device.type):
            torch.manual_seed(int(self.rng_seed) + 1_000_003 * int(self.optim_step) + 7919 * rank)
            return self._stage_loss(batch)

    @staticmethod
    def _refuse_non_finite_batch(batch: dict[str, Any]) -> None:
        """A NaN/Inf action or state would turn every weight NaN at the next step: stop, naming where it came from."""
        for key in (ACTION, OBS_STATE, OBS_ENV_STATE):
            value = batch.get(key)
            if value is None:
                continue
            bad = ~torch.isfinite(value.flatten(1)).all(dim=1)
            if bad.any():
                where = {k: batch[k][bad].tolist() for k in ("episode_index", "index") if k in batch}
                raise ValueError(f"Non-finite (NaN/Inf) '{key}' in the training batch at {where or 'unknown frames'}.")

    def _stage_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        self.train(self.training)  # re-apply the stage's module modes
        self._refuse_non_finite_batch(batch)
        stage = self.stage
        actions, state = batch[ACTION], batch.get(OBS_STATE)
        text = self._text_embedding(batch)
        obs, quantized, loss, logs = None, None, None, {}
        if stage == 1:
            obs = self.observation_encoder(batch, text)
            out = self.vqvae(actions, state, obs.tokens)
            loss, l1 = vq_loss(out.actions_hat, actions, out.quantized, self.config.vq_beta, batch.get("action_is_pad"))
            quantized = out.quantized
            logs = {
                "l1_loss": l1.item(),
                "codebook_loss": quantized.codebook_loss.item(),
                "commitment_loss": quantized.commitment_loss.item(),
            }
        else:
            if self.vqvae_steps_done == 0:
                raise RuntimeError(
                    "Stage 2 (latent diffusion) needs a trained VQ-VAE, but this policy has taken no stage-1 step. "
                    "Start it from a stage-1 checkpoint: --policy.path=<run>/checkpoints/last/pretrained_model "
                    "--policy.training_stage=diffusion."
                )
            with torch.no_grad():
                quantized = self.vqvae.quantize_chunk(actions, state)
                if self.finetuned_decoder is not None:  # the frozen tokens the decoder's copy reads
                    obs = self.observation_encoder(batch, text)
        if self.denoiser_trains:
            if int(self.optim_step) == self._denoiser_first_step():
                self._start_stage2_copies()
            diffusion_loss, cond = self._denoiser_loss(batch, text, obs, quantized.z_q.detach())
            loss = diffusion_loss if loss is None else loss + diffusion_loss
            logs["diffusion_loss"] = diffusion_loss.item()
            if self.finetuned_decoder is not None:
                decoder_loss, sampled_l1 = self._finetuned_decoder_loss(batch, obs.tokens, cond.detach(), quantized.z_q)
                loss = loss + decoder_loss
                logs.update({"finetuned_decoder_l1": decoder_loss.item(), "sampled_codes_l1": sampled_l1.item()})
        perplexity, codes_in_use = VectorQuantizer.usage(quantized.indices, self.config.codebook_size)
        logs.update({"stage": stage, "codebook_perplexity": perplexity, "codes_in_use": codes_in_use})
        return loss, logs

    def _start_stage2_copies(self) -> None:
        """Stage 2's copies of stage-1 modules start from what stage 1 learned instead of from scratch, which on a
        short budget leaves the encoder too few steps to learn to see."""
        if self.denoiser_observation_encoder is not None:
            self.denoiser_observation_encoder.load_state_dict(self.observation_encoder.state_dict())
        if self.finetuned_decoder is not None:
            self.finetuned_decoder.load_state_dict(self.vqvae.decoder.state_dict())

    def _denoiser_loss(
        self, batch: dict[str, Tensor], text: Tensor | None, obs: ObservationTokens | None, z_q: Tensor
    ) -> tuple[Tensor, Tensor]:
        """The latent diffusion loss on the chunk's codes `z_q` (B, n_latent, latent_dim), and the denoiser's
        condition (B, cond_dim). `obs` is this step's stage-1 encoder output where already computed (with its
        graph when stage 1 trains too, overlapping stages), else None."""
        own_encoder = self.denoiser_observation_encoder
        if own_encoder is not None:
            obs = own_encoder(batch, text)
        elif obs is None:
            with torch.no_grad():
                obs = self.observation_encoder(batch, text)
        # Overlapping stages: `obs` keeps its graph, so the denoising loss trains the stage-1 encoder too.
        cond = self.denoiser_condition(obs)
        return self.latent_diffusion.loss(z_q, cond), cond

    def _finetuned_decoder_loss(
        self, batch: dict[str, Tensor], tokens: Tensor, cond: Tensor, z_q: Tensor
    ) -> tuple[Tensor, Tensor]:
        """The stage-2 decoder copy's L1 on the demonstrated chunk, decoded with the frozen stage-1 observation
        tokens (B, n_obs_tokens, hidden_dim) from the codes the denoiser samples under `cond` (B, cond_dim) and
        from the chunk's own codes `z_q` (B, n_latent, latent_dim), averaged; and the sampled codes' part alone
        (the policy's own L1 on this batch)."""
        with torch.no_grad():
            z_e = self.vqvae.quantizer.snap(self.latent_diffusion.sample(cond))
        b = z_q.shape[0]
        actions_hat = self.finetuned_decoder(torch.cat([z_e, z_q.detach()]), torch.cat([tokens, tokens]))
        actions, is_pad = batch[ACTION], batch.get("action_is_pad")
        sampled = chunk_l1(actions_hat[:b], actions, is_pad)
        return (sampled + chunk_l1(actions_hat[b:], actions, is_pad)) / 2, sampled

    # Inference ------------------------------------------------------------------------------------------------

    def reset(self) -> None:
        self._action_queue: deque[Tensor] = deque(maxlen=self.config.n_action_steps)
        self._temporal_ensembler = (
            ACTTemporalEnsembler(self.config.temporal_ensemble_coeff, self.config.chunk_size)
            if self.config.temporal_ensemble_coeff is not None
            else None
        )

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """Noise -> K DDIM steps -> `z_h` -> snap to nearest codes `z_e` -> decode: (B, chunk_size, action_dim).

        `noise` (B, n_latent, latent_dim) fixes the initial Gaussian sample.
        """
        self._check_instructions(batch.get("task"))
        text = self._text_embedding(batch)
        obs, cond = self._encode_observation(batch, text)
        z_h = self._inference_stage2_modules()["latent_diffusion"].sample(cond, noise)
        z_e = self.vqvae.quantizer.snap(z_h)
        # float32 also under mixed precision: the unnormalizer and the env expect it (numpy has no bf16).
        return self.inference_decoder(z_e, obs.tokens).float()

    def _check_instructions(self, tasks: list[str] | str | None) -> None:
        """Reports (config.unseen_instruction = warn, once each) or refuses instructions absent from training."""
        if not self.config.use_language or tasks is None or not self.training_instructions:
            return
        for task in [tasks] if isinstance(tasks, str) else tasks:
            if task in self.training_instructions or task in self._reported_instructions:
                continue
            message = (
                f"Instruction {task!r} was not among the {len(self.training_instructions)} training instructions "
                f"{sorted(self.training_instructions)}"
            )
            if self.config.unseen_instruction == "error":
                raise ValueError(message + " (--policy.unseen_instruction=error).")
            logging.warning(message + "; acting on its text embedding.")
            self._reported_instructions.add(task)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """Next action (B, action_dim), predicting a new chunk every `n_action_steps` steps (with
        `temporal_ensemble_coeff`: every step, the action is the weighted mean over the overlapping chunks)."""
        if self._temporal_ensembler is not None:
            return self._temporal_ensembler.update(self.predict_action_chunk(batch, noise=noise))
        if not self._action_queue:
            chunk = self.predict_action_chunk(batch, noise=noise)[:, : self.config.n_action_steps]
            self._action_queue.extend(chunk.transpose(0, 1))
        return self._action_queue.popleft()

    # Loading --------------------------------------------------------------------------------------------------

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """config.json, codebook_health.json (`VectorQuantizer.health()`), then `model.safetensors` with format,
        digest and training instructions in its header."""
        self.config._save_pretrained(save_directory)
        health = {"optim_step": int(self.optim_step), "vqvae_steps_done": int(self.vqvae_steps_done),
                  **self.vqvae.quantizer.health()}
        (Path(save_directory) / "codebook_health.json").write_text(json.dumps(health, indent=1))
        save_weights(
            self.state_dict() if state_dict is None else state_dict,
            Path(save_directory) / "model.safetensors",
            sorted(self.training_instructions),
        )

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """Verified loading: a config.json or weights of another plugin version, truncated or tampered weights,
        and missing/unexpected keys are refused (LeRobot only logs the latter; a partial policy acts blind)."""
        config_file = Path(model_file).with_name("config.json")
        if config_file.is_file():
            check_config_format(config_file)
        state_dict, instructions = load_weights(model_file, device=str(resolve_safetensors_device(map_location)))
        missing, unexpected = model.load_state_dict(state_dict, strict=False)
        if missing or unexpected:
            raise ValueError(
                f"Checkpoint {model_file} does not match this DiscretePolicy configuration: "
                f"missing keys {sorted(missing)}; unexpected keys {sorted(unexpected)}."
            )
        model.training_instructions |= set(instructions)
        return model
