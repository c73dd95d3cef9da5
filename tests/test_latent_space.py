import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors

from lerobot_discrete_policy.latent_space import extract, knn_task_accuracy, silhouette_by_task, tsne_figure

from conftest import TINY_POLICY_KWARGS, build_synthetic_dataset


def _clusters(shuffle: bool):
    rng = np.random.default_rng(0)
    centres = 10 * rng.normal(size=(3, 16))
    episodes = np.repeat(np.arange(12), 10)  # 12 episodes of 10 frames, 4 per task
    tasks = [f"task {e % 3}" for e in episodes]
    x = centres[episodes % 3] + rng.normal(size=(len(episodes), 16))
    if shuffle:
        x = x[rng.permutation(len(x))]
    return x, tasks, episodes


def test_metrics_are_right_on_clustered_and_near_chance_on_shuffled_embeddings():
    x, tasks, episodes = _clusters(shuffle=False)
    assert silhouette_by_task(x, tasks) > 0.8
    assert knn_task_accuracy(x, tasks, episodes) == 1.0
    x, tasks, episodes = _clusters(shuffle=True)
    assert abs(silhouette_by_task(x, tasks)) < 0.1
    assert knn_task_accuracy(x, tasks, episodes) < 0.6  # chance is 1/3


def test_tsne_figure_is_a_png(tmp_path):
    x, tasks, _ = _clusters(shuffle=False)
    path = tsne_figure({"a": x, "b": x[:, :8]}, tasks, tmp_path / "fig.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _checkpoint(policy_type: str, root, out, **kw):
    """A policy built from the dataset as lerobot-train builds it, saved with its processors."""
    meta = LeRobotDatasetMetadata("local/synthetic", root=root)
    cfg = make_policy_config(policy_type, device="cpu", push_to_hub=False, **kw)
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    for thing in (policy, pre, post):
        thing.save_pretrained(out)
    return str(out), policy


@pytest.mark.parametrize("policy_type", ["discrete", "diffusion"])
def test_embeddings_one_vector_per_frame(tmp_path, text_encoder_path, policy_type):
    root = build_synthetic_dataset(tmp_path / "ds", ["observation.image"], n_episodes=4, episode_len=12)
    if policy_type == "discrete":
        path, policy = _checkpoint("discrete", root, tmp_path / "p", text_encoder_name=text_encoder_path,
                                   **TINY_POLICY_KWARGS)
        dim = policy.config.n_latent * policy.config.latent_dim
        names = {"pre-quantization z", "post-quantization z_e"}
    else:
        path, policy = _checkpoint("diffusion", root, tmp_path / "p", vision_backbone="resnet18",
                                   pretrained_backbone_weights=None, use_group_norm=True, crop_shape=None,
                                   down_dims=(16, 32), horizon=8, n_action_steps=4)
        c = policy.config  # state + 2-D keypoints per camera, for each observation step
        dim = (c.robot_state_feature.shape[0] + 2 * c.spatial_softmax_num_keypoints) * c.n_obs_steps
        names = {"diffusion conditioning"}
    embeddings, tasks, episodes = extract(path, "local/synthetic", str(root), frames_per_episode=5)
    assert set(embeddings) == names
    assert len(tasks) == len(episodes) == 4 * 5
    for x in embeddings.values():
        assert x.shape == (20, dim) and np.isfinite(x).all()
    if policy_type == "discrete":  # post-quantization vectors are codebook entries
        codes = policy.vqvae.quantizer.codebook.weight.detach().numpy().reshape(1, -1, policy.config.latent_dim)
        z_e = embeddings["post-quantization z_e"].reshape(-1, policy.config.latent_dim)
        assert np.abs(z_e[:, None, :] - codes).sum(-1).min(1).max() < 1e-5
