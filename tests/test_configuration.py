import pytest
from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_discrete_policy import DiscreteConfig, DiscretePolicy

from conftest import make_features, make_tiny_config


def test_registered_and_paper_defaults():
    assert PreTrainedConfig.get_choice_class("discrete") is DiscreteConfig
    cfg = DiscreteConfig()
    assert (cfg.vision_backbone, cfg.text_encoder_name) == ("efficientnet_b3", "distilbert-base-uncased")
    assert cfg.pretrained_backbone_weights == "EfficientNet_B3_Weights.IMAGENET1K_V1"
    assert (cfg.codebook_size, cfg.latent_dim, cfg.n_latent, cfg.chunk_size) == (1024, 128, 8, 32)
    assert (cfg.n_encoder_layers, cfg.n_decoder_layers, cfg.hidden_dim, cfg.vq_beta) == (4, 7, 512, 1.0)
    assert cfg.use_film and cfg.use_language and cfg.num_inference_steps == 10


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_action_steps": 9, "chunk_size": 8}, "n_action_steps=9"),
        ({"temporal_ensemble_coeff": 0.01}, "needs n_action_steps=1"),
        ({"codebook_size": 1}, "codebook_size=1"),
        ({"latent_dim": 0}, "latent_dim=0"),
        ({"n_latent": 0}, "n_latent=0"),
        ({"hidden_dim": 30, "n_heads": 4}, "hidden_dim=30"),
        ({"unet_down_dims": [12], "unet_n_groups": 8}, "unet_down_dims"),
        ({"training_stage": "stage3"}, "training_stage"),
        ({"vision_backbone": "vit_b_16"}, "vision_backbone"),
        ({"denoiser_image_condition": "max"}, "denoiser_image_condition"),
        ({"optimizer_lr_denoiser_encoder": 1e-3}, "separate_denoiser_encoder=True"),
        ({"scheduler_stage1_decay": "linear"}, "scheduler_stage1_decay='linear'"),
    ],
)
def test_settings_that_cannot_work_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DiscreteConfig(**kwargs)


def test_text_encoder_path_that_does_not_exist(tmp_path):
    with pytest.raises(FileNotFoundError, match="no-model-here"):
        DiscreteConfig(text_encoder_name=str(tmp_path / "no-model-here"))


def test_no_action_feature(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    cfg.output_features = {}
    with pytest.raises(ValueError, match="'action' output feature"):
        DiscretePolicy(cfg)


def test_neither_image_nor_state(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, [], state_dim=0)
    with pytest.raises(ValueError, match="at least one input"):
        DiscretePolicy(cfg)


def test_cameras_of_different_shapes_need_resize(text_encoder_path):
    inputs, outputs = make_features(["observation.images.a"], 4, 4)
    inputs["observation.images.b"] = PolicyFeature(FeatureType.VISUAL, (3, 48, 64))
    cfg = make_tiny_config(text_encoder_path, [], resize_images_to=None)
    cfg.input_features, cfg.output_features = inputs, outputs
    with pytest.raises(ValueError, match="resize_images_to"):
        DiscretePolicy(cfg)
    cfg.resize_images_to = [32, 32]
    DiscretePolicy(cfg)  # resizing makes them compatible


def test_denoiser_start_step_is_checked(text_encoder_path):
    with pytest.raises(ValueError, match="denoiser_start_step=5 must be in \\[0, vqvae_steps=4\\]"):
        make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=4, denoiser_start_step=5)
    with pytest.raises(ValueError, match="needs training_stage='both' \\(got 'vqvae'\\)"):
        make_tiny_config(text_encoder_path, ["observation.image"], training_stage="vqvae", denoiser_start_step=0)
