"""DDP: two gloo processes on CPU give the gradients of one process on the same global batch
(full and 2-DoF weak, grid and random hypotheses, and 3-DoF weak whose in-batch negatives are
gathered across processes)."""

from __future__ import annotations

import os
import socket

import pytest
import torch
import torch.multiprocessing as mp


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _grads(cfg, data, cache_dir, rank, world):
    from cross.train.data import train_dataset, train_loader
    from cross.train.distributed import (
        DistInfo, average_gradients, reduce_scalar, step_generator, step_loss,
    )
    from cross.train.run_folder import build_model
    torch.set_num_threads(1)
    info = DistInfo(rank, world, rank)
    ds = train_dataset(cfg, data, cache_dir)
    batch = next(iter(train_loader(ds, cfg, 0, 1, rank, world)))
    model = build_model(cfg, torch.device("cpu"))
    gen = step_generator(cfg.seed, 0, info, batch.ground.shape[0])
    out = step_loss(model, batch, cfg.loss, gen, info)
    out["loss"].backward()
    params = [p for p in model.parameters() if p.requires_grad]
    average_gradients(params, world)
    loss = float(reduce_scalar(out["loss"].detach(), world))
    return loss, [p.grad.clone() if p.grad is not None else torch.zeros_like(p) for p in params]


def _worker(rank, world, port, cfg_json, data, cache_dir, out_path):
    import torch.distributed as dist

    from cross.train.config import config_from_json
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=world)
    done = False
    try:
        loss, grads = _grads(config_from_json(cfg_json, "cfg"), data, cache_dir, rank, world)
        if rank == 0:
            torch.save({"loss": loss, "grads": grads}, out_path)
        dist.barrier()   # both finished before either tears down (rank 0 hosts the TCP store)
        done = True
    finally:
        dist.destroy_process_group()
    if done:   # skip the interpreter's teardown, where gloo's threads can abort a finished
        os._exit(0)   # process (SIGABRT "terminate called without an active exception", CI)


# random hypotheses: every process draws the global batch's block and keeps its rows
@pytest.mark.parametrize("supervision,mode", [("full", "grid"), ("full", "random"),
                                              ("weak_2dof", "random"), ("weak_3dof", "grid")])
def test_two_gloo_processes_match_one(tiny_dataset, tiny_train_config, tmp_path, supervision,
                                      mode):
    loss = tiny_train_config.loss
    hyp = loss.hypotheses.model_copy(update={"mode": mode, "n_random": 64})
    cfg = tiny_train_config.model_copy(update={
        "loss": loss.model_copy(update={"supervision": supervision, "hypotheses": hyp}),
        "optim": tiny_train_config.optim.model_copy(update={"batch_size": 4})})
    # the built-in CNN normalises with GroupNorm: no batch statistics to synchronise
    from cross.train.run_folder import build_model
    assert not any(isinstance(m, torch.nn.modules.batchnorm._BatchNorm)
                   for m in build_model(cfg, torch.device("cpu")).modules())
    # build the cache once, so the two processes only read it
    from cross.train.data import train_dataset
    train_dataset(cfg, tiny_dataset, tmp_path)
    loss1, g1 = _grads(cfg, tiny_dataset, tmp_path, 0, 1)
    out = tmp_path / "ddp.pt"
    mp.spawn(_worker, args=(2, _free_port(), cfg.to_json(), str(tiny_dataset), str(tmp_path),
                            str(out)), nprocs=2, join=True)
    res = torch.load(out, weights_only=True)
    assert res["loss"] == pytest.approx(loss1, rel=1e-5)
    assert len(res["grads"]) == len(g1)
    for a, b in zip(res["grads"], g1):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
