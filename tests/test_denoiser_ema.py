import pytest
import torch
from torch import nn

from lerobot_discrete_policy import DiscretePolicy
from lerobot_discrete_policy.denoiser_ema import DenoiserEMA

from conftest import make_batch, make_tiny_config
from test_modeling import _train_steps


class _Net(nn.Module):
    def __init__(self):
        super().__init__()
        self.linear = nn.Linear(3, 2)
        self.register_buffer("ready", torch.zeros((), dtype=torch.bool))


def test_average_starts_at_the_live_weights_then_follows_the_warm_up_decay():
    live = _Net()
    ema = DenoiserEMA(live, power=0.75, max_decay=0.9999)
    assert not ema.ready and not any(p.requires_grad for p in ema.parameters())
    ema.update_parameters(live)
    assert ema.ready and torch.equal(ema.module.linear.weight, live.linear.weight)
    first = live.linear.weight.detach().clone()
    with torch.no_grad():
        live.linear.weight.add_(1.0)
    live.ready.fill_(True)
    ema.update_parameters(live)
    decay = 1 - 2 ** -0.75
    assert ema.decay(1) == pytest.approx(decay)
    assert torch.allclose(ema.module.linear.weight, decay * first + (1 - decay) * live.linear.weight)
    assert bool(ema.module.ready)  # non-float buffers take the live value
    assert int(ema.n_averaged) == 2


def test_decay_is_capped_at_max_decay():
    ema = DenoiserEMA(_Net(), power=0.75, max_decay=0.99)
    assert ema.decay(0) == 0.0
    assert ema.decay(10) == pytest.approx(1 - 11 ** -0.75)
    assert ema.decay(10**6) == 0.99


def test_policy_averages_stage_2_only_and_predicts_with_the_average(text_encoder_path, tmp_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2, separate_denoiser_encoder=True,
                           denoiser_ema=True)
    policy = DiscretePolicy(cfg)
    ema = policy.denoiser_ema
    assert set(ema.module) == {"latent_diffusion", "denoiser_condition", "denoiser_observation_encoder"}
    ema_params = {id(p) for p in ema.parameters()}
    assert not any(id(p) in ema_params for g in policy.get_optim_params() for p in g["params"])
    batch = make_batch(cfg, text_encoder_path)
    _train_steps(policy, batch, 2)
    assert not ema.ready  # stage 1 does not touch it
    _train_steps(policy, batch, 1)
    assert int(ema.n_averaged) == 1
    # The first stage-2 step's weights, the denoiser's encoder included (copied from stage 1's, then one step).
    live = policy._stage2_modules().state_dict()
    assert all(torch.equal(v, live[k]) for k, v in ema.module.state_dict().items())
    _train_steps(policy, batch, 3)
    assert int(ema.n_averaged) == 4

    policy.eval()
    noise = torch.randn(3, cfg.n_latent, cfg.latent_dim, generator=torch.Generator().manual_seed(0))
    # The denoiser's latents before the snap: a few steps of training may leave both on the same codes (and so the
    # same actions), which then depends on the weights' random init, i.e. on the tests run before this one.
    sampled = []
    snap = policy.vqvae.quantizer.snap
    policy.vqvae.quantizer.snap = lambda z_h: (sampled.append(z_h), snap(z_h))[1]
    with_ema = policy.predict_action_chunk(batch, noise=noise)
    policy.denoiser_ema = None
    policy.predict_action_chunk(batch, noise=noise)
    assert not torch.equal(*sampled)  # the average lags the live weights
    del policy.vqvae.quantizer.snap
    policy._stage2_modules().load_state_dict(ema.module.state_dict())
    assert torch.equal(policy.predict_action_chunk(batch, noise=noise), with_ema)

    policy.denoiser_ema = ema
    policy.save_pretrained(tmp_path)
    loaded = DiscretePolicy.from_pretrained(tmp_path).eval()
    assert int(loaded.denoiser_ema.n_averaged) == 4
    assert torch.equal(loaded.predict_action_chunk(batch, noise=noise), with_ema)


def test_bad_ema_settings_are_refused(text_encoder_path):
    with pytest.raises(ValueError, match="denoiser_ema_max_decay=1.0"):
        make_tiny_config(text_encoder_path, ["observation.image"], denoiser_ema=True, denoiser_ema_max_decay=1.0)
    with pytest.raises(ValueError, match="denoiser_ema_power=0"):
        make_tiny_config(text_encoder_path, ["observation.image"], denoiser_ema=True, denoiser_ema_power=0)
