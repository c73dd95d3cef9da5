"""Where does a trained Discrete Policy lose the demonstrations' actions, task by task? On the frames of its own
training dataset it measures, per task, the L1 (normalized action units, padding excluded) of
- stage 1 alone: the VQ-VAE reconstructing the demonstrated chunk from its own codes (`recon_l1`, and per action
  dimension), the floor of everything the policy can do;
- the whole policy: DDIM-sampled latents snapped to codes and decoded by `policy.inference_decoder` (`policy_l1`;
  with `finetune_decoder_on_samples` the decoder's stage-2 copy, which can beat stage 1's own), and how often the
  snapped codes equal the VQ-VAE encoder's codes of the demonstrated chunk (`code_agreement`);
and of the demonstrations themselves, how far the demonstrated action moves from one step to the next
(`demo_step_change_per_dim`, mean |a_t+1 - a_t| in the same units): an expert that switches abruptly (MetaWorld's
pick-out-of-hole expert hops its hand up and down on a 1 cm threshold) gives chunks whose switch times the latent
codes (the checkpoint's `n_latent`) must carry.
How the VQ-VAE decoder shares the chunk between the codes and the observation: `recon_l1_other_frame` decodes each
chunk's own codes with the observation (cameras, state, instruction) of another frame of the same task (from another
demonstration where the batch has one), `recon_l1_other_codes` that frame's codes with the chunk's own observation.
`recon_l1_other_frame` close to `recon_l1` and `recon_l1_other_codes` far above it: the codes alone carry the chunk,
so stage 1 gives the observation encoder little to learn and stage 2 must read the codes off weak features.
A task whose `recon_l1` is high fails in stage 1 whatever stage 2 learns; one with low `recon_l1` and low
`code_agreement` fails in stage 2. BENCHMARKS.md puts each task's numbers beside its success in the run's row.

    python examples/error_per_task.py --policy_path <run>/checkpoints/last/pretrained_model --tasks mt10 \
        --dataset_root outputs/bench/tier_s/data/mt10 [--every 10] [--out examples/results/error_per_task.jsonl]

Frames are attributed to tasks by episode: `metaworld_demos` writes `--episodes` per task in the order of `--tasks`
(LeRobot gives push-v3 and push-back-v3 the same instruction, so the instruction alone cannot tell them apart); each
frame's instruction is checked against its task's.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from provenance import checkpoint_written, utc_stamp
from stage2_probe import load_run


def chunk_l1_per_sample(
    pred: torch.Tensor, target: torch.Tensor, is_pad: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean |pred - target| over each chunk's real (unpadded) steps: per sample (B,) and per sample and action
    dimension (B, action_dim). pred, target: (B, chunk_size, action_dim); is_pad: (B, chunk_size) bool. (The
    library's `vqvae.chunk_l1` is the training loss: one scalar pooled over the batch.)"""
    keep = (~is_pad).float().unsqueeze(-1)
    per_dim = ((pred - target).abs() * keep).sum(1) / keep.sum(1).clamp(min=1)
    return per_dim.mean(1), per_dim


def chunk_step_change(target: torch.Tensor, is_pad: torch.Tensor) -> torch.Tensor:
    """Mean |a_t+1 - a_t| over each chunk's consecutive real steps, per sample and action dimension (B, action_dim).
    target: (B, chunk_size, action_dim); is_pad: (B, chunk_size) bool."""
    keep = (~is_pad[:, 1:] & ~is_pad[:, :-1]).float().unsqueeze(-1)
    return ((target[:, 1:] - target[:, :-1]).abs() * keep).sum(1) / keep.sum(1).clamp(min=1)


def same_task_partners(tasks: list[str], episodes: list[int], generator: torch.Generator) -> list[int | None]:
    """For each frame, another frame of the same task: from another episode if the list has one, else another frame
    of its own episode, else None. tasks, episodes: one entry per frame."""
    partners: list[int | None] = []
    for k, (task, episode) in enumerate(zip(tasks, episodes)):
        others = [j for j, (t, e) in enumerate(zip(tasks, episodes)) if t == task and e != episode]
        others = others or [j for j, t in enumerate(tasks) if t == task and j != k]
        partners.append(others[int(torch.randint(len(others), (1,), generator=generator))] if others else None)
    return partners


def training_of(policy_path: Path) -> dict | None:
    """The run's budget and seed from the checkpoint's train_config.json (lerobot-train writes it beside the
    weights), so a checkpoint with no success row still says how it was trained."""
    path = policy_path / "train_config.json"
    if not path.exists():
        return None
    cfg = json.loads(path.read_text())
    return {"steps": cfg["steps"], "vqvae_steps": cfg["policy"]["vqvae_steps"], "seed": cfg["seed"],
            "batch_size": cfg["batch_size"], "dataset_root": cfg["dataset"]["root"]}


def main() -> None:
    from lerobot.envs.metaworld import TASK_DESCRIPTIONS

    from lerobot_discrete_policy.metaworld_demos import resolve_tasks

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy_path", required=True)
    parser.add_argument("--dataset_repo_id", default="local/metaworld")
    parser.add_argument("--dataset_root", required=True)
    parser.add_argument("--tasks", required=True, help="the task set the dataset was written for, as in its command")
    parser.add_argument("--episodes", type=int, default=20, help="demonstrations per task in the dataset")
    parser.add_argument("--every", type=int, default=10, help="use every n-th frame")
    parser.add_argument("--out", type=Path, help="append one JSON line here (BENCHMARKS.md reads it)")
    args = parser.parse_args()
    torch.manual_seed(0)  # the DDIM noise
    partner_rng = torch.Generator().manual_seed(0)
    policy, pre, _, ds = load_run(args.policy_path, args.dataset_repo_id, args.dataset_root)
    tasks = resolve_tasks(args.tasks)
    if ds.meta.total_episodes != len(tasks) * args.episodes:
        raise ValueError(f"{args.dataset_root} has {ds.meta.total_episodes} episodes, not {len(tasks)} tasks x "
                         f"{args.episodes} (--tasks {args.tasks}, --episodes {args.episodes}).")
    sums: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    frames = np.arange(0, len(ds), args.every)
    with torch.no_grad():
        for i in range(0, len(frames), 128):
            batch = pre(torch.utils.data.default_collate([ds[int(j)] for j in frames[i : i + 128]]))
            obs, cond = policy._encode_observation(batch, policy._text_embedding(batch))
            actions, is_pad = batch["action"], batch["action_is_pad"]
            stage1 = policy.vqvae(actions, batch.get("observation.state"), obs.tokens)
            recon, recon_dims = chunk_l1_per_sample(stage1.actions_hat, actions, is_pad)
            step_change = chunk_step_change(actions, is_pad)
            z_h = policy._inference_stage2_modules()["latent_diffusion"].sample(cond)
            decoded = policy.inference_decoder(policy.vqvae.quantizer.snap(z_h), obs.tokens)
            full, _ = chunk_l1_per_sample(decoded, actions, is_pad)
            agree = (policy.vqvae.quantizer.nearest_code(z_h) == stage1.quantized.indices).float().mean(1)
            episodes = batch["episode_index"].tolist()
            frame_tasks = [tasks[episode // args.episodes] for episode in episodes]
            partners = same_task_partners(frame_tasks, episodes, partner_rng)
            swapped = [j if j is not None else k for k, j in enumerate(partners)]
            other_frame, _ = chunk_l1_per_sample(
                policy.vqvae.decoder(stage1.quantized.z_q, obs.tokens[swapped]), actions, is_pad
            )
            other_codes, _ = chunk_l1_per_sample(
                policy.vqvae.decoder(stage1.quantized.z_q[swapped], obs.tokens), actions, is_pad
            )
            for k, (instruction, task) in enumerate(zip(batch["task"], frame_tasks)):
                if instruction != TASK_DESCRIPTIONS[task]:
                    raise ValueError(f"episode {episodes[k]} of {args.dataset_root} is {instruction!r}, but the "
                                     f"{args.episodes} per task of --tasks {args.tasks} put it in {task}.")
                acc = sums[task]
                if partners[k] is not None:
                    acc["recon_l1_other_frame"].append(other_frame[k].item())
                    acc["recon_l1_other_codes"].append(other_codes[k].item())
                acc["recon_l1"].append(recon[k].item())
                acc["recon_l1_per_dim"].append(recon_dims[k].numpy())
                acc["demo_step_change_per_dim"].append(step_change[k].numpy())
                acc["policy_l1"].append(full[k].item())
                acc["code_agreement"].append(agree[k].item())
    per_task = {
        task: {"frames": len(acc["recon_l1"]),
               **{key: round(float(np.mean(acc[key])), 4) if acc[key] else None  # a task of one frame: no partner
                  for key in ("recon_l1", "recon_l1_other_frame", "recon_l1_other_codes", "policy_l1",
                              "code_agreement")},
               **{key: [round(float(v), 4) for v in np.mean(acc[key], 0)]
                  for key in ("recon_l1_per_dim", "demo_step_change_per_dim")}}
        for task, acc in sums.items()
    }
    names = ds.meta.features["action"]["names"]
    named = isinstance(names, list) and len(names) == ds.meta.features["action"]["shape"][0]
    row = {"checkpoint": args.policy_path, "tasks": args.tasks, "dataset_root": args.dataset_root, "every": args.every,
           "action_names": names if named else None,
           "optim_step": int(policy.optim_step), "vqvae_steps_done": int(policy.vqvae_steps_done),
           "trained": training_of(Path(args.policy_path)),
           "checkpoint_written": checkpoint_written(args.policy_path),
           "per_task": per_task, "command": "python examples/error_per_task.py " + " ".join(sys.argv[1:]),
           "date": utc_stamp()}
    for task, m in per_task.items():
        swaps = ", ".join(f"with another frame's {what} " + ("n/a" if m[key] is None else f"{m[key]:.3f}")
                          for what, key in (("observation", "recon_l1_other_frame"), ("codes", "recon_l1_other_codes")))
        print(f"{task:28s} {m['frames']:4d} frames: stage-1 L1 {m['recon_l1']:.3f} (per dim {m['recon_l1_per_dim']}), "
              f"{swaps}, "
              f"policy L1 {m['policy_l1']:.3f}, codes equal to the encoder's {m['code_agreement']:.1%}")
    if args.out:
        with args.out.open("a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
