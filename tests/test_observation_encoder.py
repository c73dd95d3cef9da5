import pytest
import torch

from lerobot_discrete_policy.observation_encoder import FiLM, FiLMVisionBackbone, ObservationEncoder

from conftest import make_tiny_config


def test_film_is_identity_at_init():
    film = FiLM(cond_dim=5, num_channels=3)
    x = torch.randn(2, 3, 4, 4)
    assert torch.equal(film(x, torch.randn(2, 5)), x)


@pytest.mark.parametrize("name", ["resnet18", "efficientnet_b0"])
def test_film_backbone_at_init_computes_the_plain_backbone(name):
    torch.manual_seed(0)
    with_film = FiLMVisionBackbone(name, None, cond_dim=6).eval()
    without = FiLMVisionBackbone(name, None, cond_dim=None).eval()
    without.load_state_dict({k: v for k, v in with_film.state_dict().items() if not k.startswith("films.")})
    images = torch.rand(2, 3, 64, 64)
    assert torch.allclose(with_film(images, torch.randn(2, 6)), without(images, None))


def test_backbone_runs_channels_last_and_gives_the_default_layouts_features():
    torch.manual_seed(0)
    bb = FiLMVisionBackbone("efficientnet_b0", None, cond_dim=4).eval()
    for film in bb.films:
        torch.nn.init.normal_(film.proj.weight, std=0.1)
    seen = []
    bb.stem.register_forward_hook(lambda m, inp, out: seen.append(inp[0].is_contiguous(memory_format=torch.channels_last)))
    images, cond = torch.rand(2, 3, 64, 64), torch.randn(2, 4)
    out = bb(images, cond)
    assert seen == [True]
    x = bb.stem((images - bb.mean) / bb.std)  # the same layers in the default (NCHW) layout
    for stage, film in zip(bb.stages, bb.films):
        x = film(stage(x), cond)
    reference = bb.head(x)
    assert reference.is_contiguous() and torch.allclose(out, reference, atol=1e-5)
    assert all(p.is_contiguous() for p in bb.parameters())  # safetensors can save them


def test_film_makes_features_depend_on_language_once_trained():
    bb = FiLMVisionBackbone("resnet18", None, cond_dim=4).eval()
    for film in bb.films:
        torch.nn.init.normal_(film.proj.weight)
    images = torch.rand(1, 3, 64, 64).repeat(2, 1, 1, 1)
    out = bb(images, torch.randn(2, 4))
    assert not torch.allclose(out[0], out[1])


@pytest.mark.parametrize("n_cameras", [1, 2, 4])
def test_tokens_and_condition_shapes(text_encoder_path, n_cameras):
    cams = [f"observation.images.cam{i}" for i in range(n_cameras)]
    cfg = make_tiny_config(text_encoder_path, cams, state_dim=7)
    enc = ObservationEncoder(cfg, text_embed_dim=10)
    batch = {k: torch.rand(2, 3, 48, 48) for k in cams}  # resized to resize_images_to=[32, 32]
    batch["observation.state"] = torch.randn(2, 7)
    out = enc(batch, torch.randn(2, 10))
    per_camera = 1  # 32x32 input / stride 32
    assert out.tokens.shape == (2, 2 + n_cameras * per_camera, cfg.hidden_dim)  # language + state + images
    assert out.vector_features.shape == (2, 2, cfg.hidden_dim) and enc.n_vector == 2
    assert [m.shape for m in out.image_maps] == [(2, cfg.hidden_dim, 1, 1)] * n_cameras
    assert enc.image_map_sizes() == [(1, 1)] * n_cameras


def test_missing_camera_is_named(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.images.left", "observation.images.right"])
    enc = ObservationEncoder(cfg, text_embed_dim=10)
    batch = {"observation.images.left": torch.rand(1, 3, 32, 32), "observation.state": torch.randn(1, 4)}
    with pytest.raises(KeyError, match="observation.images.right"):
        enc(batch, torch.randn(1, 10))


def test_missing_camera_names_the_episodes(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.images.left", "observation.images.right"])
    enc = ObservationEncoder(cfg, text_embed_dim=10)
    batch = {
        "observation.images.left": torch.rand(2, 3, 32, 32),
        "observation.state": torch.randn(2, 4),
        "episode_index": torch.tensor([3, 7]),
    }
    with pytest.raises(KeyError, match=r"observation.images.right.*episodes \[3, 7\]"):
        enc(batch, torch.randn(2, 10))


def test_image_size_other_than_training_is_refused_or_resized(text_encoder_path):
    batch = {"observation.image": torch.rand(1, 3, 48, 48), "observation.state": torch.randn(1, 4)}
    fixed = make_tiny_config(text_encoder_path, ["observation.image"], resize_images_to=None)
    with pytest.raises(ValueError, match=r"'observation.image' gives images of shape \(3, 48, 48\).*\(3, 32, 32\)"):
        ObservationEncoder(fixed, text_embed_dim=10)(batch, torch.randn(1, 10))
    resized = make_tiny_config(text_encoder_path, ["observation.image"], resize_images_to=[32, 32])
    out = ObservationEncoder(resized, text_embed_dim=10)(batch, torch.randn(1, 10))
    assert out.tokens.shape[1] == 2 + 1  # as many image tokens as at the 32x32 training size
