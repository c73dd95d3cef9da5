"""Two gloo ranks under DDP (as `accelerate launch` runs lerobot-train) against one process at the same global batch."""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import socket
import time
import warnings
from datetime import timedelta

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch.nn.parallel import DistributedDataParallel

from lerobot_discrete_policy import DiscretePolicy
from lerobot_discrete_policy.latent_diffusion import LatentDiffusion

from conftest import make_batch, make_tiny_config

STEPS, VQVAE_STEPS, GLOBAL_BATCH = 6, 3, 8


def _policy(text_encoder: str, **kw) -> DiscretePolicy:
    torch.manual_seed(0)
    cfg = make_tiny_config(text_encoder, ["observation.image"], vqvae_steps=VQVAE_STEPS, dropout=0.0, **kw)
    return DiscretePolicy(cfg)


def _train(policy: torch.nn.Module, inner: DiscretePolicy, batches: list[dict]) -> tuple[list[float], list[dict]]:
    """lerobot-train's loop: forward, backward, step, policy.update(); returns losses and per-step state."""
    opt = torch.optim.AdamW([p for g in inner.get_optim_params() for p in g["params"]], lr=1e-3)
    losses, states = [], []
    for batch in batches:
        loss, logs = policy(batch)
        loss.backward()
        opt.step()
        opt.zero_grad()
        inner.update()
        losses.append(loss.item())
        q, ld = inner.vqvae.quantizer, inner.latent_diffusion
        states.append({
            "stage": logs["stage"], "optim_step": int(inner.optim_step),
            "codebook": q.codebook.weight.detach().clone(), "ema_usage": q.ema_usage.clone(),
            "latent_mean": ld.latent_mean.clone(), "latent_std": ld.latent_std.clone(),
            "params": torch.cat([p.detach().flatten() for p in inner.parameters()]),
        })
    return losses, states


def _batches(text_encoder: str, policy: DiscretePolicy) -> list[dict]:
    return [make_batch(policy.config, text_encoder, batch_size=GLOBAL_BATCH, seed=s) for s in range(STEPS)]


def _stats_latents() -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    return torch.randn(GLOBAL_BATCH, 4, 8, generator=g) * torch.linspace(0.5, 3, 8) + torch.arange(8.0)


def _register_stack_dump(rank: int, out_dir: str) -> None:
    """On SIGUSR1, write every thread's Python stack to `<out_dir>/stacks_rank<rank>.txt` (the parent sends it to a
    rank that does not exit, so the warning says where it hangs). faulthandler writes from the signal handler, so it
    works while the rank is blocked in C code."""
    stacks = open(os.path.join(out_dir, f"stacks_rank{rank}.txt"), "w")  # noqa: SIM115 (open for the process's life)
    faulthandler.register(signal.SIGUSR1, file=stacks, all_threads=True)


def _rank_main(rank: int, world: int, port: int, text_encoder: str, out_dir: str, kw: dict) -> None:
    _register_stack_dump(rank, out_dir)
    # A bounded rendezvous: a rank that never arrives fails the run instead of blocking the other one forever.
    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world,
                            timeout=timedelta(seconds=120))
    torch.set_num_threads(1)
    inner = _policy(text_encoder, **kw)
    ddp = DistributedDataParallel(inner, find_unused_parameters=True)  # what accelerate/lerobot-train use
    shard = GLOBAL_BATCH // world
    mine = [{k: v[rank * shard:(rank + 1) * shard] for k, v in b.items()} for b in _batches(text_encoder, inner)]
    losses, states = _train(ddp, inner, mine)
    mean_losses = []
    for loss in losses:
        t = torch.tensor(loss)
        dist.all_reduce(t)
        mean_losses.append(t.item() / world)
    # every rank's state, gathered to compare
    same = {}
    for key in ("stage", "optim_step", "codebook", "ema_usage", "latent_mean", "latent_std", "params"):
        per_step = []
        for s in states:
            value = torch.as_tensor(s[key], dtype=torch.float64).flatten()
            gathered = [torch.empty_like(value) for _ in range(world)]
            dist.all_gather(gathered, value)
            per_step.append(all(torch.equal(gathered[0], g) for g in gathered[1:]))
        same[key] = per_step
    # the latent standardization alone, on latents that differ between the ranks
    z = _stats_latents()[rank * shard:(rank + 1) * shard]
    stats = LatentDiffusion(inner.config, global_cond_dim=4)
    stats.fit_latent_stats(z)
    if rank == 0:  # written whole or not at all: the parent may read it while the ranks are still exiting
        torch.save(
            {"losses": mean_losses, "same": same, "states": states, "stats": (stats.latent_mean, stats.latent_std)},
            os.path.join(out_dir, "ddp.pt.tmp"),
        )
        os.replace(os.path.join(out_dir, "ddp.pt.tmp"), os.path.join(out_dir, "ddp.pt"))
    # In the CI of 2026-12-15 rank 1 hung after this function returned, while its locals (the DDP reducer, which
    # holds the gloo group) were freed after the group was destroyed and rank 0 (the rendezvous store's host) had
    # gone. So free DDP while both ranks are still in the group, and leave it together.
    dist.barrier()
    del ddp
    gc.collect()
    dist.barrier()
    dist.destroy_process_group()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stacks_of_live_ranks(ctx, out_dir) -> str:
    """Asks each rank still alive for its threads' stacks (`_register_stack_dump`) and returns them."""
    alive = [(rank, p) for rank, p in enumerate(ctx.processes) if p.is_alive()]
    for _, p in alive:
        os.kill(p.pid, signal.SIGUSR1)
    time.sleep(2)
    dumps = []
    for rank, _ in alive:
        path = out_dir / f"stacks_rank{rank}.txt"
        dumps.append(f"--- rank {rank} ---\n" + (path.read_text() if path.exists() else "(no stack file)\n"))
    return "".join(dumps)


def _run_ddp(text_encoder: str, tmp_path, deadline_s: float = 420.0, attempts: int = 2, grace_s: float = 60.0,
             rank_main=_rank_main, **kw) -> dict:
    """Runs `rank_main` on 2 spawned ranks. Once (2026-12-14, fresh-clone CI) one spawned rank vanished before the
    rendezvous and the other waited forever; so each attempt has a deadline, and a rendezvous that fails (not a
    failed assertion inside a rank) is retried once on a fresh port, with a warning."""
    for attempt in range(1, attempts + 1):
        ctx = mp.start_processes(rank_main, args=(2, _free_port(), text_encoder, str(tmp_path), kw), nprocs=2,
                                 start_method="spawn", join=False)
        start = time.monotonic()
        finished_at = None
        try:
            while not ctx.join(timeout=5):
                if (tmp_path / "ddp.pt").exists():
                    # Every collective is done and rank 0 wrote the results. In the full-suite fresh-clone CI of
                    # 2026-12-15 the ranks then never exited (twice, 420 s each; never seen alone): allow a grace
                    # period, then kill them and check the results, which is what the test is about; the warning
                    # carries the stacks of the ranks that are still alive, to find the hang.
                    finished_at = finished_at or time.monotonic()
                    if time.monotonic() - finished_at > grace_s:
                        warnings.warn(f"the DDP ranks wrote their results but did not exit within {grace_s:.0f} s; "
                                      f"killed. Their stacks:\n{_stacks_of_live_ranks(ctx, tmp_path)}")
                        for p in ctx.processes:
                            if p.is_alive():
                                p.kill()
                        break
                if time.monotonic() - start > deadline_s:
                    raise TimeoutError(f"the 2 ranks did not finish within {deadline_s:.0f} s")
            return torch.load(tmp_path / "ddp.pt", weights_only=False)
        except (TimeoutError, mp.ProcessRaisedException, mp.ProcessExitedException) as e:
            for p in ctx.processes:
                if p.is_alive():
                    p.kill()
            rendezvous = isinstance(e, TimeoutError) or any(
                s in str(e) for s in ("DistStoreError", "timed out", "Connection", "Timeout")
            )
            if attempt == attempts or not rendezvous or (tmp_path / "ddp.pt").exists():
                raise
            warnings.warn(f"DDP rendezvous failed ({type(e).__name__}: {str(e)[-300:]}); retrying on a fresh port")
    raise AssertionError("unreachable")


def _lingering_rank_main(rank: int, world: int, port: int, text_encoder: str, out_dir: str, kw: dict) -> None:
    """Writes its results like `_rank_main`, then does not exit (rank 1), as the ranks once did in CI."""
    _register_stack_dump(rank, out_dir)
    if rank == 0:
        torch.save({"rank": 0}, os.path.join(out_dir, "ddp.pt"))
        return
    time.sleep(600)


def test_a_rank_that_does_not_exit_is_killed_and_its_stack_reported(tmp_path):
    with pytest.warns(UserWarning, match="did not exit within 1 s") as caught:
        result = _run_ddp("unused", tmp_path, grace_s=1.0, rank_main=_lingering_rank_main)
    assert result == {"rank": 0}
    message = str(next(w.message for w in caught if "did not exit" in str(w.message)))
    assert "--- rank 1 ---" in message and "_lingering_rank_main" in message and "rank 0 ---" not in message


def test_ranks_stay_identical_through_both_stages(text_encoder_path, tmp_path):
    # codebook data init and dead-code restarts on (threshold high enough that restarts happen)
    result = _run_ddp(text_encoder_path, tmp_path, dead_code_threshold=0.9)
    assert [s["stage"] for s in result["states"]] == [1, 1, 1, 2, 2, 2]  # the switch after VQVAE_STEPS on both
    for key, per_step in result["same"].items():
        assert all(per_step), f"{key} differs across ranks at steps {[i for i, ok in enumerate(per_step) if not ok]}"
    codebooks = [s["codebook"] for s in result["states"]]
    assert not torch.equal(codebooks[0], codebooks[1])  # it did change (training + restarts), identically


def test_loss_curve_and_latent_stats_match_one_process_at_the_same_global_batch(text_encoder_path, tmp_path):
    # Codebook maintenance draws random encoder outputs (rank 0's under DDP): off, so both runs are deterministic
    kw = {"codebook_data_init": False, "dead_code_threshold": 0.0}
    ddp = _run_ddp(text_encoder_path, tmp_path, **kw)
    single = _policy(text_encoder_path, **kw)
    losses, states = _train(single, single, _batches(text_encoder_path, single))
    # stage 1 is deterministic: the mean of the ranks' losses is the global-batch loss, gradients are averaged
    assert ddp["losses"][:VQVAE_STEPS] == pytest.approx(losses[:VQVAE_STEPS], rel=1e-4)
    # stage 2 draws diffusion noise per rank; its latent standardization is the global batch's
    reference = LatentDiffusion(single.config, global_cond_dim=4)
    reference.fit_latent_stats(_stats_latents())
    mean, std = ddp["stats"]
    assert torch.allclose(mean, reference.latent_mean, atol=1e-5) and torch.allclose(std, reference.latent_std)
