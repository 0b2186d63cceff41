"""Random streams of the training loop: seeding, and the RNG states (Python, NumPy, torch CPU
and CUDA) as tensors for the checkpoint (no pickle). NumPy's legacy global generator is seeded
and saved too: data code may draw from it."""

from __future__ import annotations

import random
from collections.abc import Mapping

import numpy as np
import torch
import torch.distributed as dist

from mtgnav.training.distributed import Dist


def seed_all(seed: int) -> None:
    """Seed Python's, NumPy's legacy global and torch's generators."""
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002
    torch.manual_seed(seed)


def rng_tensors(device: torch.device) -> dict[str, torch.Tensor]:
    """This process's RNG states (Python, NumPy, torch CPU and CUDA) as tensors."""
    version, internal, gauss = random.getstate()
    _, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002
    out = {
        "python": torch.tensor([version, *internal], dtype=torch.int64),
        "python_gauss": torch.tensor([gauss is not None, gauss or 0.0], dtype=torch.float64),
        "numpy": torch.from_numpy(np.asarray(keys, np.int64)),
        "numpy_meta": torch.tensor([pos, has_gauss, cached], dtype=torch.float64),
        "torch": torch.get_rng_state(),
    }
    if device.type == "cuda":
        out["cuda"] = torch.cuda.get_rng_state(device)
    return out


def set_rng(states: Mapping[str, torch.Tensor], device: torch.device) -> None:
    """Restore the states ``rng_tensors`` returned."""
    py = states["python"].tolist()
    has_gauss, gauss = states["python_gauss"].tolist()
    random.setstate((int(py[0]), tuple(int(v) for v in py[1:]), gauss if has_gauss else None))
    pos, np_has_gauss, cached = states["numpy_meta"].tolist()
    keys = states["numpy"].numpy().astype(np.uint32)
    np.random.set_state(("MT19937", keys, int(pos), int(np_has_gauss), float(cached)))  # noqa: NPY002
    torch.set_rng_state(states["torch"])
    if device.type == "cuda" and "cuda" in states:
        torch.cuda.set_rng_state(states["cuda"], device)


def gather_rng(dst: Dist, device: torch.device) -> dict[str, torch.Tensor]:
    """RNG states of all ranks, keyed ``rank<r>.<name>`` (a collective when distributed)."""
    local = rng_tensors(device)
    if dst.world == 1:
        return {f"rank0.{k}": v for k, v in local.items()}
    comm = device if device.type == "cuda" else torch.device("cpu")
    out = {}
    for name in sorted(local):
        t = local[name].to(comm)
        parts = [torch.empty_like(t) for _ in range(dst.world)]
        dist.all_gather(parts, t)
        out.update({f"rank{r}.{name}": p.cpu() for r, p in enumerate(parts)})
    return out
