"""Training throughput: samples/s and peak memory of the CPU training configs (a few steps).

    python benchmarks/train.py [--configs scenarios/train/vigor-full.yaml ...] [--steps 3]
                               [--data DATASET]

For each config (default: tiny and the six vigor-* / kitti-* CPU configs) it runs, in its own
process (so the peak RSS is that config's), a warm-up step and then `--steps` timed optimizer
steps (loss + backward + AdamW) on batches of the trainer's data path, and prints samples/s,
seconds per step, the 15-minute step budget and the peak memory (CPU: max RSS; CUDA: max
allocated). Data: `--data` (a dataset with a train split of the config's camera model), else a
synthetic dataset (simworld.dataset.synthetic) of the config's camera model in a temp folder.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["tiny"] + [f"{d}-{s}" for d in ("vigor", "kitti")
                      for s in ("full", "weak_2dof", "weak_3dof")]


def synthetic(root: Path, model: str, n: int) -> Path:
    from simworld.dataset.synthetic import make_sample, write_towns
    from simworld.dataset.writer import DatasetWriter
    scen = {"name": "bench"}
    w = DatasetWriter.create(root, scen)
    ids = []
    size = {"equirect": (512, 256), "pinhole": (624, 192)}[model]   # each scenario's
    for i in range(n):
        s = make_sample(f"b{i:05d}", model=model, width=size[0], height=size[1], sat_size=256,
                        seed=i)
        w.write_sample(s)
        ids.append(s.sample_id)
    write_towns(w, [{"town_id": "town0"}])
    w.finalize(scen, {"train": ids}, "bench")
    return root


def one(config: str, steps: int, data: str | None) -> dict:
    import torch

    from cross.train.checkpoint import lr_at
    from cross.train.config import load_train_config
    from cross.train.data import train_dataset, train_loader
    from cross.train.distributed import DistInfo, step_loss
    from cross.train.run_folder import build_model, select_device
    from cross.train.trainer import build_optimizer
    cfg = load_train_config(config)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = select_device(cfg.device, DistInfo())
    with tempfile.TemporaryDirectory() as tmp:
        model_kind = "pinhole" if "kitti" in Path(config).stem else "equirect"
        root = Path(data) if data else synthetic(Path(tmp) / "ds", model_kind,
                                                 cfg.optim.batch_size * (steps + 1))
        ds = train_dataset(cfg, root, Path(tmp))
        model = build_model(cfg, device)
        opt = build_optimizer(cfg, model)
        times = []
        for s, batch in enumerate(train_loader(ds, cfg, 0, steps + 1)):
            batch = batch.to(device)
            if device.type == "cuda":
                torch.cuda.synchronize()
            t0 = time.perf_counter()
            for g in opt.param_groups:
                g["lr"] = lr_at(s, cfg.optim.lr, cfg.optim.warmup_steps, 1000)
            out = step_loss(model, batch, cfg.loss, torch.Generator().manual_seed(s), DistInfo())
            opt.zero_grad()
            out["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            if device.type == "cuda":
                torch.cuda.synchronize()
            times.append(time.perf_counter() - t0)
        per_step = sum(times[1:]) / max(1, len(times) - 1)
        peak = (torch.cuda.max_memory_allocated() / 2**20 if device.type == "cuda"
                else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        h = cfg.loss.hypotheses
        return {"config": Path(config).stem, "device": str(device),
                "batch": cfg.optim.batch_size, "K": h.n_xy ** 2 * h.n_yaw,
                "ground": list(cfg.data.ground_size), "sat": cfg.data.sat_size,
                "s_per_step": per_step, "samples_per_s": cfg.optim.batch_size / per_step,
                "steps_in_15_min": int(900 / per_step), "config_max_steps": cfg.optim.max_steps,
                "peak_mem_mib": peak}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="*", default=None)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--data", default=None)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.steps, args.data)))
        return
    configs = args.configs or [str(ROOT / "scenarios" / "train" / f"{c}.yaml") for c in DEFAULT]
    print(f"{'config':<18} {'device':<6} {'B':>2} {'K':>5} {'ground':>8} {'sat':>4} "
          f"{'s/step':>7} {'samples/s':>9} {'steps/15min':>11} {'max_steps':>9} {'peak MiB':>8}")
    for c in configs:
        cmd = [sys.executable, __file__, "--one", c, "--steps", str(args.steps)]
        if args.data:
            cmd += ["--data", args.data]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode:
            print(f"{Path(c).stem}: failed: {p.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(p.stdout.strip().splitlines()[-1])
        print(f"{r['config']:<18} {r['device']:<6} {r['batch']:>2} {r['K']:>5} "
              f"{r['ground'][0]}x{r['ground'][1]:<4} {r['sat']:>4} {r['s_per_step']:>7.2f} "
              f"{r['samples_per_s']:>9.2f} {r['steps_in_15_min']:>11} "
              f"{str(r['config_max_steps']):>9} {r['peak_mem_mib']:>8.0f}", flush=True)


if __name__ == "__main__":
    main()
