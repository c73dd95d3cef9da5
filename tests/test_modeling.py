import dataclasses
import json
import pytest
import torch
from safetensors.torch import load_file

from lerobot_discrete_policy import DiscretePolicy
from lerobot_discrete_policy.checkpoints import save_weights

from conftest import TASKS, make_batch, make_tiny_config


@pytest.mark.parametrize("n_cameras, dim", [(1, 4), (2, 7), (4, 14)])
def test_outputs_have_the_right_shapes(text_encoder_path, n_cameras, dim):
    cams = ["observation.image"] if n_cameras == 1 else [f"observation.images.cam{i}" for i in range(n_cameras)]
    cfg = make_tiny_config(text_encoder_path, cams, state_dim=dim, action_dim=dim)
    policy = DiscretePolicy(cfg)
    batch = make_batch(cfg, text_encoder_path, batch_size=3)
    loss, logs = policy.forward(batch)
    assert loss.ndim == 0 and logs["stage"] == 1
    policy.eval()
    assert policy.predict_action_chunk(batch).shape == (3, cfg.chunk_size, dim)
    assert policy.select_action(batch).shape == (3, dim)


def test_action_queue_refills_every_n_action_steps_and_reset_clears_it(text_encoder_path, monkeypatch):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], chunk_size=4, n_action_steps=3)
    policy = DiscretePolicy(cfg).eval()
    batch = make_batch(cfg, text_encoder_path, batch_size=2)
    calls = []
    chunk = torch.arange(2 * 4 * 4, dtype=torch.float32).view(2, 4, 4)
    monkeypatch.setattr(policy, "predict_action_chunk", lambda b, noise=None: calls.append(1) or chunk)
    actions = [policy.select_action(batch) for _ in range(4)]
    assert len(calls) == 2
    assert torch.equal(actions[1], chunk[:, 1]) and torch.equal(actions[3], chunk[:, 0])
    policy.reset()
    policy.select_action(batch)
    assert len(calls) == 3


def test_temporal_ensembling_averages_every_chunk_that_covers_the_step(text_encoder_path, monkeypatch):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], chunk_size=4, n_action_steps=1,
                           temporal_ensemble_coeff=0.5)
    policy = DiscretePolicy(cfg).eval()
    batch = make_batch(cfg, text_encoder_path, batch_size=2)
    # Chunk k (predicted at step k) proposes the value 10 * k + j for step k + j.
    chunks = iter(torch.full((2, 4, 4), 10.0 * k) + torch.arange(4.0).view(1, 4, 1) for k in range(3))
    monkeypatch.setattr(policy, "predict_action_chunk", lambda b, noise=None: next(chunks))
    actions = [policy.select_action(batch) for _ in range(3)]
    w = torch.exp(-0.5 * torch.arange(3.0))  # w_0 for the oldest chunk
    # Step 2 is covered by chunk 0 (its action 2), chunk 1 (its action 1) and chunk 2 (its action 0).
    expected = (w * torch.tensor([0.0 + 2, 10.0 + 1, 20.0 + 0])).sum() / w.sum()
    assert torch.equal(actions[0], torch.zeros(2, 4))
    assert torch.allclose(actions[2], torch.full((2, 4), expected.item()))
    policy.reset()
    monkeypatch.setattr(policy, "predict_action_chunk", lambda b, noise=None: torch.full((2, 4, 4), 7.0))
    assert torch.equal(policy.select_action(batch), torch.full((2, 4), 7.0))  # nothing of the last episode left


def _train_steps(policy, batch, n, after_forward=None):
    """`n` optimizer steps with a fresh optimizer and schedule; `after_forward()` runs between each loss and its step."""
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-2)
    # A horizon past the stage split: the scheduler refuses a run whose stage 2 never starts, and these tests train
    # a stage-1 stretch in one call and go on in the next.
    horizon = max(n, policy.config.vqvae_steps + 1)
    sched = dataclasses.replace(policy.config.get_scheduler_preset(), num_warmup_steps=0).build(opt, horizon)
    logs = []
    for _ in range(n):
        policy.train()
        loss, log = policy.forward(batch)
        if after_forward is not None:
            after_forward()
        loss.backward()
        opt.step()
        opt.zero_grad()
        sched.step()
        policy.update()
        logs.append(log)
    return logs


def test_stage_switch_freezes_the_vqvae(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2)
    policy = DiscretePolicy(cfg)
    batch = make_batch(cfg, text_encoder_path)
    diff0 = {k: v.clone() for k, v in policy.latent_diffusion.state_dict().items()}
    logs = _train_steps(policy, batch, 2)
    assert [log["stage"] for log in logs] == [1, 1] and "l1_loss" in logs[0]
    assert all(torch.equal(v, policy.latent_diffusion.state_dict()[k]) for k, v in diff0.items())
    frozen = {k: v.clone() for k, v in policy.vqvae.state_dict().items()}
    frozen_obs = {k: v.clone() for k, v in policy.observation_encoder.state_dict().items()}
    logs = _train_steps(policy, batch, 3)
    assert [log["stage"] for log in logs] == [2, 2, 2] and "diffusion_loss" in logs[0]
    assert all(torch.equal(v, policy.vqvae.state_dict()[k]) for k, v in frozen.items())
    assert all(torch.equal(v, policy.observation_encoder.state_dict()[k]) for k, v in frozen_obs.items())
    policy.train()
    assert policy.training and not policy.vqvae.training and not policy.observation_encoder.training
    assert policy.latent_diffusion.training
    assert int(policy.optim_step) == 5 and int(policy.vqvae_steps_done) == 2


def test_separate_denoiser_encoder_starts_as_the_stage_1_encoder_and_trains_in_stage_2(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2, separate_denoiser_encoder=True,
                           optimizer_lr=1e-3, optimizer_lr_diffusion=1e-2)
    policy = DiscretePolicy(cfg)
    own = policy.denoiser_observation_encoder
    own_groups = [g for g in policy.get_optim_params() if any(p is q for p in own.parameters() for q in g["params"])]
    assert {(g["stage"], g["lr"]) for g in own_groups} == {(2, 1e-3)}
    batch = make_batch(cfg, text_encoder_path)

    def snapshot(m: torch.nn.Module) -> dict:
        return {k: v.clone() for k, v in m.state_dict().items()}

    def same(a: dict, b: dict) -> bool:
        return all(torch.equal(v, b[k]) for k, v in a.items())

    untouched, read = snapshot(own), []  # read[i]: (original, copy) as step i's loss saw them
    _train_steps(policy, batch, 5, after_forward=lambda: read.append((snapshot(policy.observation_encoder),
                                                                      snapshot(own))))
    frozen = snapshot(policy.observation_encoder)
    assert same(read[1][1], untouched)  # stage 1 trains the original only
    assert not same(read[0][0], frozen)
    assert same(read[2][1], frozen)  # the first stage-2 step reads a copy of the trained original
    assert not same(read[3][1], read[2][1]) and not same(read[4][1], read[3][1])  # fine-tuned, never re-copied
    assert same(frozen, snapshot(policy.observation_encoder)) and same(read[2][0], frozen)  # decoder's stays frozen


def test_finetuned_decoder_starts_as_the_stage_1_decoder_trains_on_sampled_codes_and_decodes_at_inference(
    text_encoder_path, monkeypatch, tmp_path
):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2, finetune_decoder_on_samples=True)
    policy = DiscretePolicy(cfg)
    copy = policy.finetuned_decoder
    groups = [g for g in policy.get_optim_params() if any(p is q for p in copy.parameters() for q in g["params"])]
    assert [g["stage"] for g in groups] == [2]
    batch = make_batch(cfg, text_encoder_path)
    sampled = []
    real_sample = policy.latent_diffusion.sample
    monkeypatch.setattr(policy.latent_diffusion, "sample", lambda *a, **k: sampled.append(1) or real_sample(*a, **k))
    read = []  # read[i]: (stage-1 decoder, copy) as step i's loss saw them
    logs = _train_steps(policy, batch, 4, after_forward=lambda: read.append((_snapshot(policy.vqvae.decoder),
                                                                            _snapshot(copy))))
    assert len(sampled) == 2  # the denoiser samples codes at each stage-2 step only
    assert "sampled_codes_l1" not in logs[1] and logs[2]["sampled_codes_l1"] > 0
    frozen = _snapshot(policy.vqvae.decoder)
    assert not _same(read[0][0], frozen) and _same(read[2][0], frozen)  # stage 1 trains the original, then frozen
    assert _same(read[2][1], frozen)  # the first stage-2 step reads a copy of the trained original
    assert not _same(read[3][1], read[2][1])  # fine-tuned, never re-copied
    policy.eval()
    assert policy.inference_decoder is copy
    z = torch.randn(3, cfg.n_latent, cfg.latent_dim)
    policy.save_pretrained(tmp_path)
    loaded = DiscretePolicy.from_pretrained(tmp_path).eval()
    assert torch.equal(loaded.predict_action_chunk(batch, noise=z), policy.predict_action_chunk(batch, noise=z))
    decoded = []
    monkeypatch.setattr(copy, "forward", lambda z_e, tokens: decoded.append(z_e) or torch.zeros(3, cfg.chunk_size, 4))
    assert torch.equal(policy.predict_action_chunk(batch, noise=z), torch.zeros(3, cfg.chunk_size, 4))
    assert len(decoded) == 1  # inference decodes with the fine-tuned copy, not the stage-1 decoder


def test_finetuned_decoder_refuses_overlapping_stages(text_encoder_path):
    with pytest.raises(ValueError, match="finetune_decoder_on_samples=True with denoiser_start_step=1"):
        make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2, finetune_decoder_on_samples=True,
                         denoiser_start_step=1)


def _snapshot(m: torch.nn.Module) -> dict:
    return {k: v.clone() for k, v in m.state_dict().items()}


def _same(a: dict, b: dict) -> bool:
    return all(torch.equal(v, b[k]) for k, v in a.items())


def test_overlapping_stages_train_the_denoiser_from_its_start_step_and_its_loss_reaches_the_encoder(
    text_encoder_path,
):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=4, denoiser_start_step=2)
    policy = DiscretePolicy(cfg)
    batch = make_batch(cfg, text_encoder_path)
    denoiser0 = _snapshot(policy.latent_diffusion)
    logs = _train_steps(policy, batch, 2)
    assert [log["stage"] for log in logs] == [1, 1] and not any("diffusion_loss" in log for log in logs)
    assert _same(denoiser0, _snapshot(policy.latent_diffusion))
    logs = _train_steps(policy, batch, 2)
    assert [log["stage"] for log in logs] == [1, 1] and all({"l1_loss", "diffusion_loss"} <= set(log) for log in logs)
    assert not _same(denoiser0, _snapshot(policy.latent_diffusion))

    def grads(start: int | None) -> dict[str, torch.Tensor]:
        policy.config.denoiser_start_step = start
        policy.zero_grad()
        policy.forward(batch)[0].backward()
        return {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}

    policy.optim_step.fill_(3)  # an overlapping step, taken twice: with and without the denoiser's loss
    with_denoiser, vqvae_only = grads(2), grads(None)
    backbone = [n for n in vqvae_only if n.startswith("observation_encoder.backbones")]
    assert backbone and any(not torch.allclose(with_denoiser[n], vqvae_only[n]) for n in backbone)
    # The codes are the denoiser's targets, not something its loss may move.
    assert all(torch.allclose(with_denoiser[n], g) for n, g in vqvae_only.items() if n.startswith("vqvae."))


def test_overlapping_stages_copy_the_separate_denoiser_encoder_at_the_start_step(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=4, denoiser_start_step=2,
                           separate_denoiser_encoder=True)
    policy = DiscretePolicy(cfg)
    own, batch, read = policy.denoiser_observation_encoder, make_batch(cfg, text_encoder_path), []
    untouched = _snapshot(own)  # read[i]: (stage-1 encoder, denoiser's encoder) as step i's loss saw them
    _train_steps(policy, batch, 4, after_forward=lambda: read.append((_snapshot(policy.observation_encoder),
                                                                      _snapshot(own))))
    assert _same(read[1][1], untouched) and not _same(read[1][0], untouched)
    assert _same(read[2][1], read[2][0])  # copied as the denoiser starts
    assert not _same(read[3][0], read[2][0]) and not _same(read[3][1], read[2][1])  # then each trains on its own
    assert not _same(read[3][0], read[3][1])


def test_denoiser_encoder_learning_rate_can_be_set_apart_from_stage_1s(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], separate_denoiser_encoder=True,
                           optimizer_lr=1e-3, optimizer_lr_diffusion=1e-2, optimizer_lr_denoiser_encoder=5e-3)
    policy = DiscretePolicy(cfg)
    own = {id(p) for p in policy.denoiser_observation_encoder.parameters()}
    lrs = {(g["stage"], g.get("lr", cfg.optimizer_lr), all(id(p) in own for p in g["params"]))
           for g in policy.get_optim_params()}
    assert lrs == {(1, 1e-3, False), (2, 1e-2, False), (2, 5e-3, True)}


def test_flattened_image_condition_trains_in_stage_2_only_and_survives_a_save_load(text_encoder_path, tmp_path):
    cams = ["observation.images.a", "observation.images.b"]
    cfg = make_tiny_config(text_encoder_path, cams, vqvae_steps=1, denoiser_image_condition="flatten",
                           resize_images_to=[64, 64])
    policy = DiscretePolicy(cfg)
    assert [p.in_features for p in policy.denoiser_condition.flatten_proj] == [2 * 2 * cfg.hidden_dim] * 2
    stage2 = next(g for g in policy.get_optim_params() if g["stage"] == 2)["params"]
    assert all(any(p is q for q in stage2) for p in policy.denoiser_condition.parameters())
    batch = make_batch(cfg, text_encoder_path)
    start = {k: v.clone() for k, v in policy.denoiser_condition.state_dict().items()}
    _train_steps(policy, batch, 1)  # stage 1: the projection is not trained yet
    assert all(torch.equal(v, policy.denoiser_condition.state_dict()[k]) for k, v in start.items())
    _train_steps(policy, batch, 2)
    assert any(not torch.equal(v, policy.denoiser_condition.state_dict()[k]) for k, v in start.items())

    policy.eval().save_pretrained(tmp_path)
    loaded = DiscretePolicy.from_pretrained(tmp_path).eval()
    noise = torch.randn(3, cfg.n_latent, cfg.latent_dim, generator=torch.Generator().manual_seed(0))
    assert torch.equal(policy.predict_action_chunk(batch, noise=noise), loaded.predict_action_chunk(batch, noise=noise))


def test_mixed_precision_inference_gives_float32_actions_close_to_float32(text_encoder_path):
    # lerobot-eval --policy.use_amp=true wraps select_action in torch.autocast (bf16 on CPU); the env needs float32.
    cfg = make_tiny_config(text_encoder_path, ["observation.images.a", "observation.images.b"], vqvae_steps=1)
    policy = DiscretePolicy(cfg)
    batch = make_batch(cfg, text_encoder_path)
    _train_steps(policy, batch, 3)
    policy.eval()
    noise = torch.randn(3, cfg.n_latent, cfg.latent_dim, generator=torch.Generator().manual_seed(0))
    full = policy.predict_action_chunk(batch, noise=noise)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        mixed = policy.predict_action_chunk(batch, noise=noise)
        policy.reset()
        action = policy.select_action(batch, noise=noise)
    assert mixed.dtype == torch.float32 and action.dtype == torch.float32
    assert torch.allclose(mixed, full, atol=0.1)
    assert not torch.equal(mixed, full)  # the forward passes did run in bf16


def test_int8_inference_leaves_training_unchanged_and_gives_actions_close_to_float32(text_encoder_path, tmp_path):
    cams = ["observation.images.a", "observation.images.b"]
    batch = make_batch(make_tiny_config(text_encoder_path, cams), text_encoder_path)
    policies, logs = [], []
    for int8 in (False, True):
        torch.manual_seed(0)
        policy = DiscretePolicy(make_tiny_config(text_encoder_path, cams, vqvae_steps=1, int8_inference=int8))
        logs.append(_train_steps(policy, batch, 3))
        policies.append(policy.eval())
    assert logs[0] == logs[1] and "diffusion_loss" in logs[0][-1]  # stage 2 trained in float32 with the flag on
    noise = torch.randn(3, policies[0].config.n_latent, policies[0].config.latent_dim,
                        generator=torch.Generator().manual_seed(0))
    z_float, z_int8 = (p.latent_diffusion.sample(p._encode_observation(batch, p._text_embedding(batch))[1], noise)
                       for p in policies)
    assert not torch.equal(z_int8, z_float)
    assert (z_int8 - z_float).norm() / z_float.norm() < 0.05
    # A float32 checkpoint evaluated with --policy.int8_inference=true.
    policies[0].save_pretrained(tmp_path)
    cfg = DiscretePolicy.from_pretrained(tmp_path).config
    cfg.int8_inference = True
    loaded = DiscretePolicy.from_pretrained(tmp_path, config=cfg).eval()
    torch.manual_seed(7)
    a = loaded.predict_action_chunk(batch)
    torch.manual_seed(7)
    b = policies[1].predict_action_chunk(batch)
    assert torch.equal(a, b)


def test_save_load_gives_identical_actions(text_encoder_path, tmp_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.images.a", "observation.images.b"], vqvae_steps=1)
    policy = DiscretePolicy(cfg)
    batch = make_batch(cfg, text_encoder_path)
    _train_steps(policy, batch, 3)
    policy.save_pretrained(tmp_path)
    loaded = DiscretePolicy.from_pretrained(tmp_path)
    policy.eval()
    torch.manual_seed(7)
    a = policy.predict_action_chunk(batch)
    torch.manual_seed(7)
    b = loaded.predict_action_chunk(batch)
    assert torch.equal(a, b)
    assert int(loaded.optim_step) == 3 and bool(loaded.latent_diffusion.latent_stats_ready)
    assert not any("text_model" in k for k in load_file(tmp_path / "model.safetensors"))


def test_checkpoint_with_missing_or_unexpected_keys_is_refused(text_encoder_path, tmp_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    DiscretePolicy(cfg).save_pretrained(tmp_path)
    weights = load_file(tmp_path / "model.safetensors")
    weights.pop("vqvae.quantizer.codebook.weight")
    weights["extra.weight"] = torch.zeros(1)
    save_weights(weights, tmp_path / "model.safetensors", [])
    with pytest.raises(ValueError, match=r"missing keys \['vqvae.quantizer.codebook.weight'\].*extra.weight"):
        DiscretePolicy.from_pretrained(tmp_path)


def test_language_enabled_but_no_instruction_tokens(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    batch = make_batch(cfg, text_encoder_path)
    del batch["observation.language.tokens"]
    with pytest.raises(KeyError, match="use_language=True"):
        DiscretePolicy(cfg).forward(batch)


def test_language_can_be_disabled(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], use_language=False)
    policy = DiscretePolicy(cfg)
    assert policy.language_encoder is None
    batch = make_batch(cfg, text_encoder_path)
    del batch["observation.language.tokens"]
    policy.forward(batch)


def test_param_groups_carry_their_stage_and_learning_rate(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"], optimizer_lr=1e-3, optimizer_lr_diffusion=5e-3)
    policy = DiscretePolicy(cfg)
    groups = policy.get_optim_params()
    assert [(g["stage"], g.get("lr")) for g in groups] == [(1, None), (1, 1e-3), (2, 5e-3)]
    n_params = sum(len(g["params"]) for g in groups)
    assert n_params == len(list(policy.parameters()))  # every parameter in exactly one group


def test_non_finite_training_batch_is_refused_naming_the_frames(text_encoder_path):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    batch = make_batch(cfg, text_encoder_path)
    batch["episode_index"], batch["index"] = torch.tensor([0, 4, 9]), torch.tensor([1, 50, 99])
    batch["observation.state"][1, 2] = float("nan")
    with pytest.raises(ValueError, match=r"'observation.state'.*\{'episode_index': \[4\], 'index': \[50\]\}"):
        DiscretePolicy(cfg).forward(batch)


def test_unseen_instruction_is_reported_once_or_refused(text_encoder_path, caplog):
    cfg = make_tiny_config(text_encoder_path, ["observation.image"])
    policy = DiscretePolicy(cfg).eval()
    policy.training_instructions = {TASKS[0]}
    batch = make_batch(cfg, text_encoder_path, batch_size=2)  # rows: TASKS[0], TASKS[1]
    batch["task"] = [TASKS[0], TASKS[1]]
    with caplog.at_level("WARNING"):
        policy.predict_action_chunk(batch)
        policy.predict_action_chunk(batch)
    warned = [r for r in caplog.records if "was not among the 1 training instructions" in r.message]
    assert len(warned) == 1 and TASKS[1] in warned[0].message
    strict = DiscretePolicy(make_tiny_config(text_encoder_path, ["observation.image"], unseen_instruction="error"))
    strict.training_instructions = {TASKS[0]}
    with pytest.raises(ValueError, match="unseen_instruction=error"):
        strict.eval().predict_action_chunk(batch)


def test_codebook_health_is_logged_at_the_end_of_stage_1_and_saved(text_encoder_path, tmp_path, caplog):
    policy = DiscretePolicy(make_tiny_config(text_encoder_path, ["observation.image"], vqvae_steps=2)).train()
    batch = make_batch(policy.config, text_encoder_path, batch_size=4)
    with caplog.at_level("INFO"):
        for _ in range(3):
            policy.forward(batch)
            policy.update()
    ended = [r.message for r in caplog.records if r.message.startswith("End of stage 1 (step 2)")]
    assert len(ended) == 1
    policy.save_pretrained(tmp_path)
    health = json.loads((tmp_path / "codebook_health.json").read_text())
    assert health["vqvae_steps_done"] == 2 and health["codebook_size"] == policy.config.codebook_size
    assert f"{health['codes_in_use']} of {health['codebook_size']} codes in use" in ended[0]
    assert 1 <= health["codes_in_use"] <= 4 * policy.config.n_latent  # one batch's latents picked them
