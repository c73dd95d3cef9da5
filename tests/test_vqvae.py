import pytest
import torch

from lerobot_discrete_policy.vqvae import ActionVQVAE, QuantizerOutput, VectorQuantizer, vq_loss

from conftest import make_tiny_config


def test_quantizer_picks_nearest_code_and_passes_straight_through_gradient():
    q = VectorQuantizer(codebook_size=3, latent_dim=2, data_init=False)
    with torch.no_grad():
        q.codebook.weight.copy_(torch.tensor([[0.0, 0.0], [1.0, 1.0], [-2.0, 0.0]]))
    z = torch.tensor([[[0.9, 1.2], [-1.4, 0.1], [0.1, -0.2]]], requires_grad=True)
    out = q(z)
    assert out.indices.tolist() == [[1, 2, 0]]
    assert torch.equal(out.z_q.detach(), q.codebook.weight[[1, 2, 0]][None])
    out.z_q.sum().backward()
    assert torch.equal(z.grad, torch.ones_like(z))  # straight-through: d z_q / d z = identity
    assert torch.equal(q.snap(z.detach()), out.z_q.detach())


def test_nearest_code_is_exact_under_cpu_mixed_precision():
    # `--policy.use_amp=true` runs inference under bf16 autocast; codes closer than bf16's rounding must still be told
    # apart, or the decoder gets another chunk's code.
    g = torch.Generator().manual_seed(0)
    q = VectorQuantizer(codebook_size=1024, latent_dim=128, data_init=False)
    with torch.no_grad():
        q.codebook.weight.copy_(torch.randn(1024, 128, generator=g))
    z = torch.randn(64, 8, 128, generator=g)  # a denoised z_h lies between codes
    exact = ((z.double()[..., None, :] - q.codebook.weight.double()) ** 2).sum(-1).argmin(-1)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert torch.equal(q.nearest_code(z), exact)


def test_vq_loss_matches_the_paper_formula_on_a_hand_computed_example():
    # One chunk of 2 steps x 1 action dim, one latent of dim 2.
    a = torch.tensor([[[1.0], [2.0]]])
    a_hat = torch.tensor([[[1.5], [1.0]]])
    z = torch.tensor([[[1.0, 0.0]]])
    z_e = torch.tensor([[[0.0, 2.0]]])
    quantized = QuantizerOutput(
        z_q=z_e,
        indices=torch.zeros(1, 1, dtype=torch.long),
        codebook_loss=torch.nn.functional.mse_loss(z_e, z),
        commitment_loss=torch.nn.functional.mse_loss(z, z_e),
    )
    # L1 = (0.5 + 1.0) / 2 = 0.75; each squared term = (1 + 4) / 2 = 2.5; beta = 0.5 -> 0.75 + 0.5*2.5*2 = 3.25
    total, l1 = vq_loss(a_hat, a, quantized, beta=0.5, action_is_pad=None)
    assert l1.item() == 0.75
    assert abs(total.item() - 3.25) < 1e-6


def test_vq_loss_excludes_padded_steps():
    a = torch.zeros(1, 3, 2)
    a_hat = torch.tensor([[[1.0, 1.0], [1.0, 1.0], [100.0, 100.0]]])
    q = QuantizerOutput(a_hat[:, :1], torch.zeros(1, 1, dtype=torch.long), torch.tensor(0.0), torch.tensor(0.0))
    pad = torch.tensor([[False, False, True]])
    _, l1 = vq_loss(a_hat, a, q, beta=1.0, action_is_pad=pad)
    assert l1.item() == 1.0


def test_codebook_usage_and_perplexity():
    perplexity, used = VectorQuantizer.usage(torch.tensor([0, 1, 2, 3]), codebook_size=8)
    assert used == 4 and abs(perplexity - 4.0) < 1e-5
    perplexity, used = VectorQuantizer.usage(torch.tensor([5, 5, 5]), codebook_size=8)
    assert used == 1 and abs(perplexity - 1.0) < 1e-6


def test_vqvae_shapes_and_gradients_reach_encoder_and_codebook(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], chunk_size=6, n_action_steps=2, n_latent=3,
                           latent_dim=4, codebook_size=10, hidden_dim=16, n_decoder_layers=2, dropout=0.0)
    vq = ActionVQVAE(cfg, action_dim=7, state_dim=5)
    actions, state, obs = torch.randn(2, 6, 7), torch.randn(2, 5), torch.randn(2, 9, 16)
    out = vq(actions, state, obs)
    assert out.actions_hat.shape == (2, 6, 7)
    assert out.quantized.z_q.shape == (2, 3, 4) and out.quantized.indices.shape == (2, 3)
    loss, _ = vq_loss(out.actions_hat, actions, out.quantized, 1.0, None)
    loss.backward()
    assert vq.encoder.to_latent.weight.grad.abs().sum() > 0
    assert vq.quantizer.codebook.weight.grad.abs().sum() > 0


def test_codebook_starts_from_encoder_outputs_and_dead_codes_restart():
    torch.manual_seed(0)
    q = VectorQuantizer(codebook_size=8, latent_dim=4, data_init=True, dead_code_threshold=0.5).train()
    z = 10.0 + torch.randn(2, 16, 4)  # far from the N(0, 1) initial codebook
    out = q(z)
    assert bool(q.initialized)
    assert (q.codebook.weight - 10.0).abs().mean() < 2.0  # moved onto the data
    _, used = VectorQuantizer.usage(out.indices, 8)
    assert used > 1
    # Make code 0 unused for long: its usage decays below the threshold and it is moved onto an encoder output.
    with torch.no_grad():
        q.codebook.weight[0] = 1e6
    for _ in range(80):
        q(z)
    assert q.codebook.weight[0].abs().max() < 100.0


def test_without_remedies_the_codebook_is_left_alone():
    q = VectorQuantizer(codebook_size=8, latent_dim=4, data_init=False, dead_code_threshold=0.0).train()
    before = q.codebook.weight.clone()
    q(torch.randn(2, 5, 4))
    assert torch.equal(before, q.codebook.weight)


def test_health_counts_the_codes_training_batches_pick():
    q = VectorQuantizer(codebook_size=8, latent_dim=2, data_init=False, dead_code_threshold=0.0).train()
    with torch.no_grad():
        q.codebook.weight.copy_(torch.arange(16.0).view(8, 2))
    z = torch.cat([q.codebook.weight[2].expand(30, 2), q.codebook.weight[5].expand(10, 2)]).detach()
    for _ in range(5):
        q(z.unsqueeze(0) + 0.01)
    h = q.health()
    assert h["codebook_size"] == 8 and h["codes_in_use"] == 2
    assert [i for i, v in enumerate(h["recent_picks"]) if v > 0] == [2, 5]
    p = torch.tensor([0.75, 0.25])
    assert h["perplexity"] == pytest.approx(float(torch.exp(-(p * p.log()).sum())), rel=1e-4)
    q.eval()(z.unsqueeze(0))  # inference does not count
    assert q.health() == h
