import sys
from pathlib import Path

import pytest
import torch
from torchvision.ops.misc import FrozenBatchNorm2d

from lerobot_discrete_policy.observation_encoder import FiLM, FiLMVisionBackbone, ObservationEncoder

from conftest import make_tiny_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from offline_models import make_random_torchvision_weights  # noqa: E402

PRETRAINED = {"resnet18": "ResNet18_Weights.IMAGENET1K_V1", "efficientnet_b0": "EfficientNet_B0_Weights.IMAGENET1K_V1"}


@pytest.fixture(scope="session")
def torch_home(tmp_path_factory) -> Path:
    """A torch hub cache holding random-valued files of the pretrained backbones (none can be downloaded here)."""
    home = tmp_path_factory.mktemp("torch_home")
    for weights in PRETRAINED.values():
        make_random_torchvision_weights(home, weights)
    return home


def pretrained_backbone(name: str, torch_home: Path, monkeypatch) -> FiLMVisionBackbone:
    """A backbone built through torchvision's pretrained-weights path, with non-trivial norms and FiLM layers."""
    monkeypatch.setenv("TORCH_HOME", str(torch_home))
    torch.manual_seed(0)
    bb = FiLMVisionBackbone(name, PRETRAINED[name], cond_dim=4).eval()
    with torch.no_grad():
        for m in bb.modules():
            if isinstance(m, FrozenBatchNorm2d):
                m.weight.uniform_(0.5, 1.5), m.bias.normal_(std=0.1)
                m.running_mean.normal_(std=0.1), m.running_var.uniform_(0.5, 2.0)
        for film in bb.films:
            torch.nn.init.normal_(film.proj.weight, std=0.1)
    return bb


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


@pytest.mark.parametrize("name", ["resnet18", "efficientnet_b0"])
def test_inference_folds_every_frozen_norm_into_its_convolution_with_the_same_features(name, torch_home, monkeypatch):
    bb = pretrained_backbone(name, torch_home, monkeypatch)
    keys = set(bb.state_dict())
    images, cond = torch.rand(2, 3, 64, 64), torch.randn(2, 4)
    reference = bb.extract(images, cond)  # the layers as trained: convolution, then the frozen norm
    assert bb(images, cond).requires_grad and bb._folded is None  # a forward that records gradients is not folded
    with torch.inference_mode():
        out = bb(images, cond)
    folded = bb._folded[1]
    assert not any(isinstance(m, FrozenBatchNorm2d) for m in folded.modules())
    assert sum(isinstance(m, FrozenBatchNorm2d) for m in bb.modules()) > 10 and set(bb.state_dict()) == keys
    assert torch.allclose(out, reference, rtol=1e-4, atol=1e-4 * reference.abs().max().item())


def test_the_folded_copy_is_reused_until_a_weight_changes(torch_home, monkeypatch):
    bb = pretrained_backbone("resnet18", torch_home, monkeypatch)
    images, cond = torch.rand(1, 3, 64, 64), torch.randn(1, 4)
    with torch.no_grad():
        bb(images, cond)
        first = bb._folded[1]
        bb(images, cond)
        assert bb._folded[1] is first
        bb.stem[0].weight.mul_(1.5)  # an optimizer step writes the weights in place
        out = bb(images, cond)
        assert bb._folded[1] is not first
        reference = bb.extract(images, cond)
    assert torch.allclose(out, reference, rtol=1e-4, atol=1e-4 * reference.abs().max().item())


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
