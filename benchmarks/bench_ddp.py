"""DDP training throughput on CPU: samples/s for 1 and 2 gloo processes, and the data's share.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_ddp.py [--procs 1 2] [--model tiny|default]
        [--batch 8] [--steps 20] [--warmup 3] [--data DIR]

Each run is ``mtgnav.training.train`` itself (what ``torchrun ... mtgnav.cli train`` runs), on
N spawned processes with one thread each, rendezvous over localhost (gloo), on a real dataset
(``--data``, or 6 small procedural worlds with the default 16 x 1800 lidar built into
``runs/bench_ddp/data`` once). A forward pre-hook on the model and the loop's ``on_step``
callback split every measured step into *data* (from the end of one step to the next forward:
the DataLoader's read, decode, distance field and collate, the copy to the device and the sensor
augmentation; the dataset's items, read in the training process as ``num_workers=0`` does, are
timed apart) and *compute* (forward, loss, backward with DDP's all-reduce, optimiser). Samples
per second count the global batch (N x ``--batch``) over the steps after ``--warmup``, less
those that open an epoch (a new DataLoader, after the loop's epoch-end checkpoint).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import tempfile
import time
from pathlib import Path

import torch
import torch.multiprocessing as mp

from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig
from mtgnav.data.dataset import MTGDataset
from mtgnav.models.config import tiny_sizes
from mtgnav.training.config import config_for_variant
from mtgnav.training.loop import train
from mtgnav.world.campus import CampusConfig

DATA = Path("runs/bench_ddp/data")


def ensure_data(root: Path) -> Path:
    """The benchmark's dataset: built (or resumed, or kept) in ``root``."""
    cfg = DatasetConfig(campus=CampusConfig(size_m=(80.0, 80.0)), frames_per_world=24, seed=3)
    build_dataset(cfg, synth_specs(6, 3), root, workers=2, progress=False)
    return root


class TimedDataset(torch.utils.data.Dataset):
    """``dataset`` recording the (start, end) of every item it reads (num_workers=0: in the
    training process, inside the step's data segment); its attributes pass through."""

    def __init__(self, dataset: torch.utils.data.Dataset):
        self.dataset = dataset
        self.spans: list[tuple[float, float]] = []

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int):
        t0 = time.perf_counter()
        item = self.dataset[index]
        self.spans.append((t0, time.perf_counter()))
        return item

    def __getattr__(self, name: str):
        return getattr(self.__dict__["dataset"], name)


def _rank(rank: int, world: int, port: int, args: dict, out: str) -> None:
    os.environ.update(
        MASTER_ADDR="127.0.0.1",
        MASTER_PORT=str(port),
        RANK=str(rank),
        WORLD_SIZE=str(world),
        LOCAL_RANK=str(rank),
        OMP_NUM_THREADS="1",
    )
    torch.set_num_threads(1)
    model = tiny_sizes() if args["model"] == "tiny" else {}
    steps = args["warmup"] + args["steps"]
    cfg = config_for_variant(
        "mtg",
        model=model,
        out=str(Path(out) / "run"),
        batch_size=args["batch"],
        epochs=10_000,
        max_steps=steps,
        val_every=10_000,
        device="cpu",
        progress=False,
        tensorboard=False,
        log_every=steps,
    )
    data = Path(args["data"])
    val = torch.utils.data.Subset(MTGDataset(data, "val"), [0])
    for key in ("manifest_id", "task", "sensor", "grid", "lidar_geometry"):
        setattr(val, key, getattr(val.dataset, key))
    forward_at: list[float] = []
    step_at: list[float] = []

    def on_step(step: int, net: torch.nn.Module) -> None:
        step_at.append(time.perf_counter())
        if step == 1:
            net.register_forward_pre_hook(lambda *_: forward_at.append(time.perf_counter()))

    train_ds = TimedDataset(MTGDataset(data, "all"))
    train(cfg, datasets=(train_ds, val), on_step=on_step)
    per_epoch = -(-len(train_ds) // world) // args["batch"]
    # Step s (1-based) ends at step_at[s - 1]; from step 2 on it starts at forward_at[s - 2].
    # A step that opens an epoch (a new DataLoader after an epoch-end checkpoint) is left out.
    kept = [s for s in range(args["warmup"] + 1, steps + 1) if (s - 1) % per_epoch]
    data_s = sum(forward_at[s - 2] - step_at[s - 2] for s in kept)
    compute_s = sum(step_at[s - 1] - forward_at[s - 2] for s in kept)
    windows = [(step_at[s - 2], forward_at[s - 2]) for s in kept]
    items_s = sum(b - a for a, b in train_ds.spans if any(lo <= a < hi for lo, hi in windows))
    result = {"data_s": data_s, "items_s": items_s, "compute_s": compute_s, "steps": len(kept)}
    (Path(out) / f"rank{rank}.json").write_text(json.dumps(result))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(procs: int, args: dict) -> dict[str, float]:
    """One run of ``procs`` processes; rank 0's timings with the global samples/s."""
    with tempfile.TemporaryDirectory(prefix="mtgnav-bench-ddp-") as out:
        mp.spawn(_rank, args=(procs, _free_port(), args, out), nprocs=procs, join=True)
        ranks = [json.loads((Path(out) / f"rank{r}.json").read_text()) for r in range(procs)]
    wall = max(r["data_s"] + r["compute_s"] for r in ranks)  # ranks wait for each other
    data = sum(r["data_s"] for r in ranks) / procs
    items = sum(r["items_s"] for r in ranks) / procs
    compute = sum(r["compute_s"] for r in ranks) / procs
    steps = ranks[0]["steps"]
    return {
        "samples_per_s": procs * args["batch"] * steps / wall,
        "step_ms": 1000 * wall / steps,
        "data_share": data / (data + compute),
        "items_share": items / (data + compute),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--procs", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--model", choices=["tiny", "default"], default="tiny")
    ap.add_argument("--batch", type=int, default=8, help="per process")
    ap.add_argument("--steps", type=int, default=20, help="measured steps")
    ap.add_argument("--warmup", type=int, default=3, help="steps before the measured ones")
    ap.add_argument("--data", type=Path, default=None, help="dataset folder (default: built)")
    ns = ap.parse_args()
    if ns.warmup < 1:
        ap.error("--warmup must be >= 1 (the first step registers the timing hook)")
    data = ns.data or ensure_data(DATA)
    args = {k: v for k, v in vars(ns).items() if k != "procs"} | {"data": str(data)}
    print(
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {args['model']} "
        f"model, batch {ns.batch} per process, {ns.steps} steps after {ns.warmup}"
    )
    base = None
    for procs in ns.procs:
        r = run(procs, args)
        base = base or r["samples_per_s"]
        print(
            f"{procs} process(es): {r['samples_per_s']:7.1f} samples/s "
            f"(x{r['samples_per_s'] / base:.2f}), {r['step_ms']:7.1f} ms/step, "
            f"data {100 * r['data_share']:4.1f}% of step time (dataset items "
            f"{100 * r['items_share']:4.1f}%, collate/copy/augmentation the rest)"
        )
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
