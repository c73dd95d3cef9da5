import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from torch import nn

from lerobot_discrete_policy.latent_diffusion import (
    DenoiserCondition,
    GemmConv1d,
    GemmConvTranspose1d,
    LatentDiffusion,
    LatentUnet1d,
    gemm_weights_cast_once,
    use_gemm_convs_,
    use_int8_gemms_,
)

from lerobot_discrete_policy.observation_encoder import ObservationTokens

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
        torch.testing.assert_close(block(x, block.step_film(step) + block.observation_film(cond)), reference)


def test_sampling_with_films_computed_once_per_chunk_equals_denoising_step_by_step(text_encoder_path):
    """`sample` computes the observation and step FiLM terms once per chunk; plain DDIM calls the UNet per step."""
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], n_latent=8, latent_dim=8, num_inference_steps=4)
    ld = LatentDiffusion(cfg, global_cond_dim=12).eval()
    for block in ld.denoiser.blocks():
        block.cond_encoder[1].bias.data.normal_()
    cond, noise = torch.randn(2, 12), torch.randn(2, 8, 8)
    x = noise.clone()
    ld.noise_scheduler.set_timesteps(4)
    with torch.no_grad():
        for t in ld.noise_scheduler.timesteps:
            x = ld.noise_scheduler.step(ld.denoiser(x, torch.full((2,), int(t)), cond), t, x).prev_sample
        torch.testing.assert_close(ld.sample(cond, noise), x * ld.latent_std + ld.latent_mean)


@pytest.mark.parametrize(
    ("spacing", "first", "last"), [("leading", 90, 0), ("trailing", 99, 9), ("linspace", 99, 0)]
)
def test_ddim_timestep_spacing_sets_the_steps_sampling_visits(text_encoder_path, spacing, first, last):
    """`trailing` starts at the last training timestep, where training saw pure noise; `leading` at 90 of 100."""
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], n_latent=8, latent_dim=8,
                           num_train_timesteps=100, num_inference_steps=10, ddim_timestep_spacing=spacing)
    ld = LatentDiffusion(cfg, global_cond_dim=12).eval()
    visited = []
    step = ld.noise_scheduler.step
    ld.noise_scheduler.step = lambda out, t, x: (visited.append(int(t)), step(out, t, x))[1]
    z = ld.sample(torch.randn(2, 12))
    assert (visited[0], visited[-1], len(visited)) == (first, last, 10) and torch.isfinite(z).all()


def test_unknown_ddim_timestep_spacing_is_refused_naming_the_choices(text_encoder_path):
    with pytest.raises(ValueError, match="ddim_timestep_spacing='uniform' must be one of .*trailing"):
        make_tiny_config(text_encoder_path, ["observation.image"], ddim_timestep_spacing="uniform")


@pytest.mark.parametrize(
    ("stock", "gemm", "kernel", "stride", "padding", "batch", "length"),
    [(nn.Conv1d, GemmConv1d, *case) for case in [(5, 1, 2, 1, 8), (3, 2, 1, 4, 8), (1, 1, 0, 2, 1), (5, 1, 2, 3, 2)]]
    + [(nn.ConvTranspose1d, GemmConvTranspose1d, *case)
       for case in [(4, 2, 1, 1, 2), (4, 2, 1, 3, 4), (4, 2, 1, 2, 1), (3, 1, 1, 2, 5), (5, 3, 0, 1, 3)]],
)
def test_gemm_conv_equals_the_layer_it_replaces_forward_and_backward(stock, gemm, kernel, stride, padding, batch,
                                                                      length):
    conv = stock(6, 10, kernel, stride, padding)
    reference = stock(6, 10, kernel, stride, padding)
    reference.load_state_dict(conv.state_dict())
    use_gemm_convs_(nn.Sequential(conv))
    assert type(conv) is gemm and list(conv.state_dict()) == ["weight", "bias"]
    x = torch.randn(batch, 6, length, requires_grad=True)
    x_ref = x.detach().clone().requires_grad_(True)
    y, y_ref = conv(x), reference(x_ref)
    assert y.shape == y_ref.shape
    torch.testing.assert_close(y, y_ref)
    y.square().sum().backward()
    y_ref.square().sum().backward()
    torch.testing.assert_close(x.grad, x_ref.grad)
    torch.testing.assert_close(conv.weight.grad, reference.weight.grad)
    torch.testing.assert_close(conv.bias.grad, reference.bias.grad)


def test_unet_runs_every_conv1d_as_gemm_with_the_weights_and_random_stream_of_stock_convs(monkeypatch):
    """Seeded runs give the same weights as before GemmConv1d: the swap draws no random numbers."""
    from lerobot_discrete_policy import latent_diffusion

    kwargs = dict(latent_dim=8, n_latent=8, global_cond_dim=10, down_dims=[16, 32, 64], kernel_size=5, n_groups=8,
                  step_embed_dim=16, use_film_scale_modulation=True)
    torch.manual_seed(0)
    unet = LatentUnet1d(**kwargs)
    rng_after = torch.get_rng_state()
    assert not [m for m in unet.modules() if type(m) in (nn.Conv1d, nn.ConvTranspose1d)]
    assert len([m for m in unet.modules() if isinstance(m, GemmConv1d)]) > 10
    assert len([m for m in unet.modules() if isinstance(m, GemmConvTranspose1d)]) == 2

    monkeypatch.setattr(latent_diffusion, "use_gemm_convs_", lambda module: module)
    torch.manual_seed(0)
    stock = LatentUnet1d(**kwargs)
    assert torch.equal(torch.get_rng_state(), rng_after)
    assert not [m for m in stock.modules() if isinstance(m, (GemmConv1d, GemmConvTranspose1d))]
    for (name, p), (_, q) in zip(unet.state_dict().items(), stock.state_dict().items(), strict=True):
        assert torch.equal(p, q), name
    z, t, cond = torch.randn(1, 8, 8), torch.tensor([7]), torch.randn(1, 10)
    torch.testing.assert_close(unet(z, t, cond), stock(z, t, cond))


def test_weights_cast_once_under_autocast_give_autocasts_own_result_and_are_dropped_after():
    unet = LatentUnet1d(latent_dim=8, n_latent=8, global_cond_dim=10, down_dims=[16, 32, 64], kernel_size=5,
                        n_groups=8, step_embed_dim=16, use_film_scale_modulation=True).eval()
    z, t, cond = torch.randn(2, 8, 8), torch.tensor([7, 50]), torch.randn(2, 10)
    convs = [m for m in unet.modules() if isinstance(m, (GemmConv1d, GemmConvTranspose1d))]
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        per_call = unet(z, t, cond)
        with gemm_weights_cast_once(unet):
            assert all(m.weight_matrix.dtype == torch.bfloat16 for m in convs)
            once = unet(z, t, cond)
    assert torch.equal(once, per_call) and per_call.dtype == torch.bfloat16
    assert all(m.weight_matrix is None for m in convs)
    with gemm_weights_cast_once(unet):  # no autocast: nothing is cast
        assert all(m.weight_matrix is None for m in convs)


def test_gemm_conv_refuses_what_it_cannot_compute():
    with pytest.raises(ValueError, match="groups=2"):
        use_gemm_convs_(nn.Sequential(nn.Conv1d(4, 4, 3, groups=2)))
    with pytest.raises(ValueError, match=r"GemmConvTranspose1d .* output_padding=\(1,\)"):
        use_gemm_convs_(nn.Sequential(nn.ConvTranspose1d(4, 4, 4, 2, 1, output_padding=1)))


def test_int8_gemm_convs_are_float32_in_training_close_in_eval_and_follow_weight_updates():
    conv, transposed = nn.Conv1d(64, 96, 5, 1, 2), nn.ConvTranspose1d(64, 96, 4, 2, 1)
    for layer in (conv, transposed):
        reference = type(layer)(64, 96, *layer.kernel_size, *layer.stride, *layer.padding)
        reference.load_state_dict(layer.state_dict())
        use_int8_gemms_(use_gemm_convs_(nn.Sequential(layer)))
        assert layer.int8_inference
        x = torch.randn(2, 64, 8)
        torch.testing.assert_close(layer.train()(x), reference(x))  # training: float32, to float rounding
        torch.testing.assert_close(layer.eval()(x), reference(x))  # gradients recorded: float32 too
        with torch.no_grad():
            y = layer.eval()(x)
            exact = reference(x)
            assert not torch.allclose(y, exact, rtol=0, atol=1e-5)  # int8 did run
            assert (y - exact).norm() / exact.norm() < 0.03
            layer.weight.mul_(-2)  # as an optimizer step or load_state_dict would change it
            reference.weight.mul_(-2)
            y, exact = layer(x), reference(x)
            assert (y - exact).norm() / exact.norm() < 0.03  # repacked, not the stale int8 weight
    with torch.inference_mode():  # a model built under inference_mode: weights without a version counter
        built = use_int8_gemms_(use_gemm_convs_(nn.Sequential(nn.Conv1d(64, 96, 5, 1, 2)))).eval()
        x = torch.randn(2, 64, 8)
        exact = F.conv1d(x, built[0].weight, built[0].bias, padding=2)
        assert (built(x) - exact).norm() / exact.norm() < 0.03


def test_denoiser_condition_mean_averages_each_map_and_flatten_keeps_positions(text_encoder_path):
    cams = ["observation.images.a", "observation.images.b"]
    vector, maps = torch.randn(3, 2, 16), [torch.randn(3, 16, 2, 2) for _ in cams]
    obs = ObservationTokens(tokens=torch.empty(3, 0, 16), vector_features=vector, image_maps=maps)
    swapped = ObservationTokens(obs.tokens, vector, [m.flip(-1) for m in maps])  # objects moved left <-> right

    mean = DenoiserCondition(make_tiny_config(text_encoder_path, cams, hidden_dim=16), 2, [(2, 2)] * 2)
    assert not list(mean.parameters())  # the paper-default path adds no weights: older checkpoints load
    expected = torch.cat([vector.flatten(1), *(m.mean(dim=(2, 3)) for m in maps)], dim=-1)
    assert mean.dim == 4 * 16 and torch.equal(mean(obs), expected) and torch.allclose(mean(swapped), expected)

    cfg = make_tiny_config(text_encoder_path, cams, hidden_dim=16, denoiser_image_condition="flatten")
    flat = DenoiserCondition(cfg, 2, [(2, 2)] * 2)
    out = flat(obs)
    assert flat.dim == 4 * 16 and out.shape == (3, 4 * 16)
    assert torch.equal(out[:, :32], vector.flatten(1))
    assert not torch.allclose(flat(swapped)[:, 32:], out[:, 32:])  # where things are reaches the denoiser
    for proj, m in zip(flat.flatten_proj, maps, strict=True):
        assert proj.in_features == m[0].numel()
