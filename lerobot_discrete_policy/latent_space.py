"""Seeing and measuring the latent space (paper Fig. 1 / Fig. 5): embeddings per frame, t-SNE by task, metrics.

    python -m lerobot_discrete_policy.latent_space --policy_path <discrete checkpoint or Hub id> \\
        [--compare_path <LeRobot diffusion checkpoint>] --dataset_repo_id local/mw --dataset_root data/mw \\
        --output outputs/latents.png

For a Discrete Policy the embeddings are the VQ-VAE encoder's latents of each frame's action chunk, before
(`z`) and after (`z_e`) quantization, flattened to (n_latent * latent_dim,). For LeRobot's `diffusion` policy they
are the features that condition its denoiser (state + image features). Beside the picture it prints, per
embedding, the silhouette score of the task labels and the k-NN task accuracy on held-out episodes (fit on the
others), so the disentanglement claim is measured rather than eyeballed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from .modeling_discrete import DiscretePolicy


def discrete_embeddings(policy: DiscretePolicy, batch: dict[str, Tensor]) -> dict[str, Tensor]:
    """Preprocessed batch -> {"pre-quantization z": (B, n_latent * latent_dim), "post-quantization z_e": same}."""
    from lerobot.utils.constants import ACTION, OBS_STATE

    z = policy.vqvae.encoder(batch[ACTION], batch.get(OBS_STATE))
    z_e = policy.vqvae.quantizer.snap(z)
    return {"pre-quantization z": z.flatten(1), "post-quantization z_e": z_e.flatten(1)}


def diffusion_embeddings(policy, batch: dict[str, Tensor]) -> dict[str, Tensor]:
    """LeRobot DiffusionPolicy: the global conditioning of its denoiser, (B, global_cond_dim)."""
    from lerobot.utils.constants import OBS_IMAGES

    batch = dict(batch)
    if policy.config.image_features:
        batch[OBS_IMAGES] = torch.stack([batch[k] for k in policy.config.image_features], dim=-4)
    return {"diffusion conditioning": policy.diffusion._prepare_global_conditioning(batch)}


@torch.no_grad()
def extract(
    policy_path: str, dataset_repo_id: str, dataset_root: str | None, frames_per_episode: int = 20,
    batch_size: int = 64,
) -> tuple[dict[str, np.ndarray], list[str], np.ndarray]:
    """Embeds `frames_per_episode` evenly spaced frames of every episode.

    Returns ({name: (N, D) embeddings}, the N frames' instructions, their (N,) episode indices).
    """
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    cfg = PreTrainedConfig.from_pretrained(policy_path)
    if cfg.type not in ("discrete", "diffusion"):
        raise ValueError(f"{policy_path} is a '{cfg.type}' policy; this command embeds 'discrete' and 'diffusion'.")
    cfg.pretrained_path = policy_path
    meta = LeRobotDatasetMetadata(dataset_repo_id, root=dataset_root)
    dataset = LeRobotDataset(dataset_repo_id, root=dataset_root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    policy = get_policy_class(cfg.type).from_pretrained(policy_path, config=cfg).eval()
    preprocessor, _ = make_pre_post_processors(cfg, pretrained_path=policy_path)
    embed = discrete_embeddings if isinstance(policy, DiscretePolicy) else diffusion_embeddings

    starts = np.asarray(meta.episodes["dataset_from_index"])
    ends = np.asarray(meta.episodes["dataset_to_index"])
    frames = np.concatenate(
        [np.linspace(s, e - 1, min(frames_per_episode, e - s)).round() for s, e in zip(starts, ends, strict=True)]
    )
    out: dict[str, list[np.ndarray]] = {}
    tasks: list[str] = []
    episodes: list[int] = []
    for i in range(0, len(frames), batch_size):
        items = [dataset[int(f)] for f in frames[i : i + batch_size]]
        batch = preprocessor(torch.utils.data.default_collate(items))
        for name, value in embed(policy, batch).items():
            out.setdefault(name, []).append(value.float().cpu().numpy())
        tasks += [it["task"] for it in items]
        episodes += [int(it["episode_index"]) for it in items]
    return {k: np.concatenate(v) for k, v in out.items()}, tasks, np.asarray(episodes)


def silhouette_by_task(embeddings: np.ndarray, tasks: list[str]) -> float:
    """Silhouette score of the task labels in embedding space (1: tight separate clusters, ~0: mixed)."""
    from sklearn.metrics import silhouette_score

    return float(silhouette_score(embeddings, tasks))


def knn_task_accuracy(
    embeddings: np.ndarray, tasks: list[str], episodes: np.ndarray, k: int = 5, held_out_fraction: float = 0.3,
    seed: int = 0,
) -> float:
    """Task classification accuracy of k-NN fit on some episodes and scored on the held-out ones' frames."""
    from sklearn.neighbors import KNeighborsClassifier

    rng = np.random.default_rng(seed)
    unique = np.unique(episodes)
    held = rng.choice(unique, size=max(1, round(held_out_fraction * len(unique))), replace=False)
    test = np.isin(episodes, held)
    labels = np.asarray(tasks)
    clf = KNeighborsClassifier(n_neighbors=min(k, int((~test).sum()))).fit(embeddings[~test], labels[~test])
    return float(clf.score(embeddings[test], labels[test]))


def tsne_figure(embeddings: dict[str, np.ndarray], tasks: list[str], path: str | Path, seed: int = 0) -> Path:
    """One t-SNE panel per embedding, points coloured by instruction, legend with the instructions -> PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    names = sorted(set(tasks))
    colours = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    fig, axes = plt.subplots(1, len(embeddings), figsize=(5 * len(embeddings), 5), squeeze=False)
    for ax, (title, x) in zip(axes[0], embeddings.items(), strict=True):
        xy = TSNE(n_components=2, perplexity=min(30.0, (len(x) - 1) / 3), random_state=seed).fit_transform(x)
        for j, name in enumerate(names):
            sel = np.asarray(tasks) == name
            ax.scatter(xy[sel, 0], xy[sel, 1], s=6, color=colours(j % colours.N), label=name)
        ax.set_title(title)
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0][-1].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, markerscale=2)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy_path", required=True, help="Discrete Policy checkpoint directory or Hub id")
    parser.add_argument("--compare_path", help="a LeRobot diffusion checkpoint to embed on the same frames")
    parser.add_argument("--dataset_repo_id", required=True)
    parser.add_argument("--dataset_root")
    parser.add_argument("--frames_per_episode", type=int, default=20)
    parser.add_argument("--output", type=Path, required=True, help="the PNG; metrics go next to it as .json")
    args = parser.parse_args()
    embeddings, tasks, episodes = extract(args.policy_path, args.dataset_repo_id, args.dataset_root,
                                          args.frames_per_episode)
    if args.compare_path:
        other, _, _ = extract(args.compare_path, args.dataset_repo_id, args.dataset_root,
                                        args.frames_per_episode)
        embeddings.update(other)  # the same frames: both read the same dataset indices
    metrics = {
        name: {
            "silhouette_by_task": silhouette_by_task(x, tasks),
            "knn_task_accuracy": knn_task_accuracy(x, tasks, episodes),
        }
        for name, x in embeddings.items()
    }
    tsne_figure(embeddings, tasks, args.output)
    command = "python -m lerobot_discrete_policy.latent_space " + " ".join(sys.argv[1:])
    args.output.with_suffix(".json").write_text(
        json.dumps({"frames": len(tasks), "metrics": metrics, "command": command}, indent=2)
    )
    for name, m in metrics.items():
        print(f"{name:28s} silhouette {m['silhouette_by_task']:+.3f}   k-NN task accuracy {m['knn_task_accuracy']:.1%}")
    print(f"wrote {args.output} and {args.output.with_suffix('.json')} ({len(tasks)} frames)")


if __name__ == "__main__":
    main()
