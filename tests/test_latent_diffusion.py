import pytest
import torch

from lerobot_discrete_policy.latent_diffusion import LatentDiffusion, LatentUnet1d

from conftest import make_tiny_config


@pytest.mark.parametrize("n_latent", [1, 6, 8, 16])
def test_unet_keeps_input_and_output_dims_identical(n_latent):
    unet = LatentUnet1d(latent_dim=8, n_latent=n_latent, global_cond_dim=10, down_dims=[16, 32, 64],
                        kernel_size=3, n_groups=8, step_embed_dim=16, use_film_scale_modulation=True)
    x = torch.randn(3, n_latent, 8)
    assert unet(x, torch.tensor([0, 5, 9]), torch.randn(3, 10)).shape == x.shape


def test_ddim_sampling_returns_the_configured_shape_and_is_seedable(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], n_latent=8, latent_dim=8, num_inference_steps=4)
    ld = LatentDiffusion(cfg, global_cond_dim=12).eval()
    cond = torch.randn(2, 12)
    noise = torch.randn(2, 8, 8)
    z1, z2 = ld.sample(cond, noise), ld.sample(cond, noise.clone())
    assert z1.shape == (2, 8, 8) and torch.equal(z1, z2)
    assert len(ld.noise_scheduler.timesteps) == 4


def test_latent_standardization_is_fitted_once_from_targets(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], latent_dim=8)
    ld = LatentDiffusion(cfg, global_cond_dim=4)
    z = 5.0 + 3.0 * torch.randn(64, cfg.n_latent, 8)
    loss = ld.loss(z, torch.randn(64, 4))
    assert loss.ndim == 0 and torch.isfinite(loss)
    assert bool(ld.latent_stats_ready)
    assert torch.allclose(ld.latent_mean, z.reshape(-1, 8).mean(0))
    assert abs(ld.latent_std.item() - 3.0) < 0.3
    mean_before = ld.latent_mean.clone()
    ld.loss(z + 100.0, torch.randn(64, 4))
    assert torch.equal(ld.latent_mean, mean_before)



@pytest.mark.parametrize("scale", [True, False])
def test_split_film_equals_lerobots_block_on_the_concatenated_condition(scale):
    """The observation FiLM term computed once per chunk gives what LeRobot's block computes from [step; obs]."""
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionConditionalResidualBlock1d

    unet = LatentUnet1d(latent_dim=8, n_latent=8, global_cond_dim=10, down_dims=[16, 32, 64],
                        kernel_size=3, n_groups=8, step_embed_dim=16, use_film_scale_modulation=scale)
    assert len(unet.blocks()) == 2 * 3 + 2 + 2 * 2
    step, cond = torch.randn(3, 16), torch.randn(3, 10)
    for block in unet.blocks():
        block.cond_encoder[1].bias.data.normal_()
        x = torch.randn(3, block.conv1.block[0].in_channels, 4)
        reference = DiffusionConditionalResidualBlock1d.forward(block, x, torch.cat([step, cond], dim=-1))
        torch.testing.assert_close(block(x, step, block.observation_film(cond)), reference)
    z, t = torch.randn(3, 8, 8), torch.tensor([0, 5, 9])
    torch.testing.assert_close(unet(z, t, film=unet.observation_film(cond)), unet(z, t, cond))
