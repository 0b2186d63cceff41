"""A tiny synthetic dataset and model config for training tests (importable by spawned ranks)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import save_file
from torch.utils.data import Dataset

from mtgnav.models.config import tiny_sizes
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.training.config import TrainConfig, config_for_variant
from mtgnav.world.localgrid import LocalGridConfig

GRID = LocalGridConfig(x_range=(-2.0, 18.0), y_range=(-18.0, 18.0), resolution=1.0)
SENSOR = SensorSpec(azimuth_resolution_deg=5.625)  # 16 x 64
TASK = TaskSpec(k=3)
GEOMETRY = SENSOR.geometry()
TINY_MODEL = tiny_sizes()


class SyntheticDataset(Dataset):
    """Random but valid samples with the keys, shapes and attributes of ``MTGDataset``."""

    def __init__(self, n: int, seed: int = 0, manifest_id: str = "synthetic0000000"):
        rng = np.random.default_rng(seed)
        r, w = GEOMETRY.shape
        h, gw = GRID.shape
        self.manifest_id = manifest_id
        self.task, self.sensor = TASK, SENSOR
        self.lidar_geometry = GEOMETRY
        self.grid = GRID
        self.items = []
        for i in range(n):
            g = int(rng.integers(1, 4))
            heading = rng.uniform(-0.8, 0.8, size=(g, 1))
            steps = np.arange(1, 17)[None, :] * rng.uniform(0.6, 0.9, size=(g, 1))
            gt = np.stack([steps * np.cos(heading), steps * np.sin(heading)], -1)
            sdf = rng.uniform(-1.0, 5.0, size=(h, gw)).astype(np.float32)
            self.items.append(
                {
                    "ranges": rng.uniform(0.5, 30.0, size=(3, r, w)).astype(np.float32),
                    "intensity": rng.uniform(0.0, 1.0, size=(3, r, w)).astype(np.float32),
                    "velocities": rng.uniform(-0.5, 1.0, size=(10, 2)).astype(np.float32),
                    "gt_paths": gt.astype(np.float32),
                    "dist_field": sdf,
                    "pose": np.zeros(3),
                    "occlusion": 0.0,
                    "index": i,
                }
            )

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> dict:
        return self.items[index]


def datasets(n_train: int = 12, n_val: int = 5) -> tuple[SyntheticDataset, SyntheticDataset]:
    return SyntheticDataset(n_train, seed=1), SyntheticDataset(n_val, seed=2)


def tiny_config(out: Path | str, variant: str = "mtg", **overrides) -> TrainConfig:
    """A config for the tiny model that trains in well under a second per epoch on a CPU."""
    model = {**TINY_MODEL, **overrides.pop("model", {})}
    base = {
        "out": str(out),
        "batch_size": 4,
        "epochs": 3,
        "lr": 1e-3,
        "device": "cpu",
        "progress": False,
        "tensorboard": False,
        "log_every": 1,
    }
    return config_for_variant(variant, model=model, **{**base, **overrides})


def ddp_worker(rank: int, world: int, port: int, out: str) -> None:
    """One rank of a gloo DDP run (torch.multiprocessing.spawn target); saves its weights."""
    from mtgnav.training.loop import train

    os.environ.update(
        MASTER_ADDR="127.0.0.1",
        MASTER_PORT=str(port),
        RANK=str(rank),
        WORLD_SIZE=str(world),
        LOCAL_RANK=str(rank),
        OMP_NUM_THREADS="1",
    )
    torch.set_num_threads(1)
    cfg = tiny_config(Path(out) / "run", epochs=2, checkpoint_every=2)
    result = train(cfg, datasets=datasets(n_train=16, n_val=5))
    weights = {k: v.detach().contiguous() for k, v in result.model.state_dict().items()}
    save_file(weights, str(Path(out) / f"rank{rank}.safetensors"))


def first_step_gradients(rank: int, world: int, per_rank: int) -> dict[str, torch.Tensor]:
    """Gradients of the tiny MTG model after one backward pass on this rank's share of the first
    global batch of the loop's epoch 0 (``DistributedSampler`` of ``SyntheticDataset(16)``), under
    DDP when ``world`` > 1. The model's noise is a fixed draw per sample (the loop draws it from
    each rank's own stream), so the global batch fixes the loss whatever the world size. In
    float64, so that a comparison measures DDP and not float32's summation order (float32
    agrees to a few 1e-7 relative)."""
    from torch.nn.parallel import DistributedDataParallel
    from torch.utils.data import DistributedSampler

    from mtgnav.data.dataset import collate
    from mtgnav.models import compute_loss, make_model

    cfg = tiny_config("unused")
    ds = SyntheticDataset(16, seed=1)
    sampler = DistributedSampler(ds, num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed)
    sampler.set_epoch(0)
    indices = list(sampler)[:per_rank]
    torch.manual_seed(cfg.seed)  # the same initial weights on every rank, as in the loop
    model = make_model(cfg.model, SENSOR, TASK, GRID).double()
    noise = torch.randn(
        model.latent.noise_shape(len(ds)), generator=torch.Generator().manual_seed(5)
    ).double()
    batch = collate([ds[i] for i in indices])
    batch = {k: v.double() if v.is_floating_point() else v for k, v in batch.items()}
    net = DistributedDataParallel(model) if world > 1 else model
    loss, _ = compute_loss(net(batch, noise=noise[indices]), batch, cfg.loss, GRID)
    loss.backward()
    return {n: p.grad.detach().clone() for n, p in model.named_parameters() if p.grad is not None}


def ddp_gradient_worker(rank: int, world: int, port: int, out: str, per_rank: int) -> None:
    """One gloo rank of ``first_step_gradients`` (torch.multiprocessing.spawn target); saves
    its gradients to ``out/grad-rank<r>.safetensors``."""
    import torch.distributed as dist

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), OMP_NUM_THREADS="1")
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=world)
    try:
        grads = first_step_gradients(rank, world, per_rank)
    finally:
        dist.destroy_process_group()
    save_file(grads, str(Path(out) / f"grad-rank{rank}.safetensors"))
