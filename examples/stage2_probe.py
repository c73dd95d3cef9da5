"""Which stage-2 objective learns faster on your data? Trains fresh latent diffusion models on cached (observation
conditioning, quantized latent) pairs from a trained Discrete Policy checkpoint, one per `--prediction_types`, and
reports on held-out frames how often the sampled-then-snapped codes equal the VQ-VAE encoder's codes, and the action
L1 of decoding them (vs the L1 of predicting zeros). No data loader in the loop, so it runs in minutes on a CPU.
The checkpoint's own denoiser is measured on the same frames first (it trained on all of them: a fit, not
held out); `--steps 0` measures only it. Each denoiser is sampled with every `--spacings` x `--inference_steps`
(DDIM's timestep spacing and step count, both inference settings), one JSON line each.

    python examples/stage2_probe.py --policy_path <run>/checkpoints/last/pretrained_model \
        --dataset_root outputs/bench/tier_s/data/mt10 --steps 1000 [--prediction_types epsilon,sample] \
        [--spacings leading,trailing --inference_steps 1,2,10]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from provenance import utc_stamp


def load_run(policy_path: str, dataset_repo_id: str, dataset_root: str):
    """A trained checkpoint in eval mode, its preprocessor, its config and the dataset with the checkpoint's
    action-chunk timestamps: (policy, preprocessor, config, dataset)."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_discrete_policy import DiscretePolicy

    cfg = PreTrainedConfig.from_pretrained(policy_path)
    cfg.pretrained_path = policy_path
    meta = LeRobotDatasetMetadata(dataset_repo_id, root=dataset_root)
    ds = LeRobotDataset(dataset_repo_id, root=dataset_root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    policy = DiscretePolicy.from_pretrained(policy_path, config=cfg).eval()
    pre, _ = make_pre_post_processors(cfg, pretrained_path=policy_path)
    return policy, pre, cfg, ds


def evenly_spaced(idx: torch.Tensor, n: int) -> torch.Tensor:
    """At most `n` entries of `idx`, evenly spaced over it (its first and last included): frames are cached in
    dataset order, episode by episode and task by task, so the first `n` would measure only the first tasks."""
    if len(idx) <= n:
        return idx
    return idx[torch.linspace(0, len(idx) - 1, n).round().long()]


def main() -> None:
    from lerobot_discrete_policy.latent_diffusion import LatentDiffusion

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy_path", required=True)
    parser.add_argument("--dataset_repo_id", default="local/metaworld")
    parser.add_argument("--dataset_root", required=True)
    parser.add_argument("--steps", type=int, default=1000, help="training steps of each fresh denoiser (0: none)")
    parser.add_argument("--batch_size", type=int, default=64)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--every", type=int, default=3, help="use every n-th frame")
    parser.add_argument("--prediction_types", default="epsilon,sample")
    parser.add_argument("--clip_x0", type=float, default=None, help="clip DDIM's x_0 estimate to [-R, R]")
    parser.add_argument("--unet_down_dims", help="the fresh denoisers' UNet widths, e.g. 128,256,512 (default: the checkpoint's)")
    parser.add_argument("--spacings", default=None, help="DDIM timestep spacings to sample with (default: the checkpoint's)")
    parser.add_argument("--inference_steps", default=None, help="DDIM step counts to sample with (default: the checkpoint's)")
    parser.add_argument("--out", type=Path, help="append one JSON line per measurement here (BENCHMARKS.md reads it)")
    args = parser.parse_args()
    torch.manual_seed(0)

    policy, pre, cfg, ds = load_run(args.policy_path, args.dataset_repo_id, args.dataset_root)
    cond, z, codes, actions, tokens = [], [], [], [], []
    frames = np.arange(0, len(ds), args.every)
    with torch.no_grad():
        for i in range(0, len(frames), 256):
            batch = pre(torch.utils.data.default_collate([ds[int(j)] for j in frames[i : i + 256]]))
            obs, c = policy._encode_observation(batch, policy._text_embedding(batch))
            q = policy.vqvae.quantize_chunk(batch["action"], batch.get("observation.state"))
            cond.append(c), z.append(q.z_q), codes.append(q.indices), actions.append(batch["action"])
            tokens.append(obs.tokens)
    cond, z, codes, actions, tokens = map(torch.cat, (cond, z, codes, actions, tokens))
    held = torch.arange(len(cond)) % 10 == 0
    train_idx = torch.where(~held)[0]
    test_idx, fit_idx = evenly_spaced(torch.where(held)[0], 256), evenly_spaced(train_idx, 256)
    print(f"{len(cond)} frames cached ({int(held.sum())} held out)")
    spacings = args.spacings.split(",") if args.spacings else [cfg.ddim_timestep_spacing]
    step_counts = [int(k) for k in args.inference_steps.split(",")] if args.inference_steps else [cfg.num_inference_steps]

    def measure(model: LatentDiffusion, denoiser: str, extra: dict) -> None:
        """Samples `model` on the held-out and the training frames with every spacing x step count."""
        for spacing in spacings:
            for k in step_counts:
                model.noise_scheduler.register_to_config(timestep_spacing=spacing)
                model.config.num_inference_steps = k
                with torch.no_grad():
                    z_h = model.sample(cond[test_idx])
                    snapped = policy.vqvae.quantizer.nearest_code(z_h)
                    pred = policy.inference_decoder(policy.vqvae.quantizer.snap(z_h), tokens[test_idx])
                    # Fit against generalization: the same measure on frames it trained on.
                    fit = policy.vqvae.quantizer.nearest_code(model.sample(cond[fit_idx])) == codes[fit_idx]
                agreement = (snapped == codes[test_idx]).float().mean().item()
                l1 = (pred - actions[test_idx]).abs().mean().item()
                row = {"denoiser": denoiser, **extra, "ddim_timestep_spacing": spacing, "inference_steps": k,
                       "code_agreement": round(agreement, 4), "train_code_agreement": round(fit.float().mean().item(), 4),
                       "action_l1": round(l1, 4), "zero_action_l1": round(actions[test_idx].abs().mean().item(), 4),
                       "z_h_std": round(z_h.std().item(), 3), "code_std": round(z[test_idx].std().item(), 3),
                       "policy_path": args.policy_path, "frames": len(cond), "frame_selection": "evenly spaced",
                       "held_out_frames": len(test_idx), "training_frames": len(fit_idx),
                       "command": "python examples/stage2_probe.py " + " ".join(sys.argv[1:]), "date": utc_stamp()}
                if args.out:
                    with args.out.open("a") as f:
                        f.write(json.dumps(row) + "\n")
                print(f"{denoiser} {extra.get('prediction_type', '')} {spacing} K={k}: held-out codes equal to the "
                      f"encoder's {agreement:.1%} (training frames: {fit.float().mean():.1%}); action L1 {l1:.3f} "
                      f"(zeros: {actions[test_idx].abs().mean():.3f}); z_h std {z_h.std():.2f} (codes: "
                      f"{z[test_idx].std():.2f})", flush=True)

    own = copy.deepcopy(policy._inference_stage2_modules()["latent_diffusion"])
    own.config = copy.deepcopy(cfg)
    measure(own, "checkpoint", {"prediction_type": cfg.prediction_type, "steps": None,
                                "unet_down_dims": list(cfg.unet_down_dims)})
    if args.steps <= 0:
        return
    for prediction_type in args.prediction_types.split(","):
        c = copy.deepcopy(cfg)
        c.prediction_type = prediction_type
        if args.unet_down_dims:
            c.unet_down_dims = tuple(int(d) for d in args.unet_down_dims.split(","))
        model = LatentDiffusion(c, cond.shape[1])
        if args.clip_x0 is not None:
            model.noise_scheduler.register_to_config(clip_sample=True, clip_sample_range=args.clip_x0)
        opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
        g = torch.Generator().manual_seed(0)
        start = time.perf_counter()
        for _ in range(args.steps):
            b = train_idx[torch.randint(len(train_idx), (args.batch_size,), generator=g)]
            loss = model.loss(z[b], cond[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
        print(f"fresh {prediction_type}: {args.steps} steps in {time.perf_counter() - start:.0f} s, last loss "
              f"{loss.item():.3f}", flush=True)
        measure(model.eval(), "fresh", {"prediction_type": prediction_type, "clip_x0": args.clip_x0,
                                         "steps": args.steps, "batch_size": args.batch_size, "lr": args.lr,
                                         "unet_down_dims": list(c.unet_down_dims), "last_loss": round(loss.item(), 4)})


if __name__ == "__main__":
    main()
