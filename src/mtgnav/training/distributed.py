"""Distributed set-up for the training loop: the process's rank and device, and the two
collectives the loop needs. Started by ``torchrun`` (env ``WORLD_SIZE`` > 1): gloo on CPU, NCCL
on CUDA."""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from mtgnav.config import ConfigError
from mtgnav.training.config import TrainConfig


@dataclass
class Dist:
    """This process's place in the run (rank 0 of 1 when not distributed)."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    created: bool = False  # this call initialised the process group (and must destroy it)

    @property
    def main(self) -> bool:
        return self.rank == 0


def resolve_device(cfg: TrainConfig, local_rank: int) -> torch.device:
    """``cfg.device`` (``auto``: CUDA when available), ``cuda`` -> ``cuda:<local_rank>``."""
    name = cfg.device
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ConfigError(f"device {cfg.device!r} requested but CUDA is not available")
        if name == "cuda":
            name = f"cuda:{local_rank}"
        torch.cuda.set_device(torch.device(name))
    return torch.device(name)


def init_distributed(cfg: TrainConfig) -> tuple[Dist, torch.device]:
    """Join the process group when ``WORLD_SIZE`` > 1; this rank and its device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist(), resolve_device(cfg, 0)
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = resolve_device(cfg, local_rank)
    created = not dist.is_initialized()
    if created:
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
    return Dist(dist.get_rank(), dist.get_world_size(), local_rank, created), device


def any_rank(flag: bool, dst: Dist, device: torch.device) -> bool:
    """True on every rank when ``flag`` is true on any (keeps ranks in lock step)."""
    if dst.world == 1:
        return flag
    t = torch.tensor([1.0 if flag else 0.0], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item() > 0)


def sum_ranks(values: dict[str, torch.Tensor], dst: Dist, device: torch.device) -> dict[str, float]:
    """Each value summed over the ranks (float64)."""
    keys = sorted(values)
    t = torch.stack([values[k].detach().to(device, torch.float64) for k in keys])
    if dst.world > 1:
        dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return dict(zip(keys, t.tolist(), strict=True))
