"""Checkpoints: a folder of safetensors and JSON files, written atomically, never pickled.

Layout of one checkpoint folder (``<run>/checkpoints/last`` or ``<run>/checkpoints/best``)::

    model.safetensors      weights (the model's state dict)
    optimizer.safetensors  optimiser state tensors, keyed "<param index>.<name>"   (resume only)
    optimizer.json         optimiser param groups, scalar state, parameter names   (resume only)
    state.safetensors      RNG states of every rank, keyed "rank<r>.<generator>"   (resume only)
    config.yaml            the complete TrainConfig, readable by humans
    checkpoint.json        format and version, config, dataset (manifest id, task and sensor
                           specs, local grid), step, epoch, metrics, model signature, loop
                           state, and the size and SHA-256 of every other file; written last

The folder is assembled under a temporary name and renamed into place, so a killed process
leaves the previous checkpoint or the new one. The read side (format constants, checkpoint.json
parsing, ``load_model``) lives in ``mtgnav.models.checkpoint`` so that a process that only
plans does not import training; this module adds saving, the training config, optimiser and RNG
state for resume, and re-exports the read side.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml
from safetensors.torch import save_file
from torch import nn
from torch.nn.parallel import DistributedDataParallel

import mtgnav
from mtgnav import safe_load
from mtgnav._io import named_write, remove_stale_temporaries, sha256_file, unwritable
from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.models.checkpoint import (
    CONFIG,
    FORMAT,
    FORMAT_VERSION,
    META,
    OPTIMIZER,
    OPTIMIZER_META,
    STATE,
    WEIGHTS,
    CheckpointError,
    DatasetInfo,
    ModelMeta,
    load_model,
    load_weights_into,
    model_signature,
    read_model_meta,
    read_tensors,
    resolve_checkpoint,
)
from mtgnav.training.config import TrainConfig

__all__ = [
    "CONFIG",
    "FORMAT",
    "FORMAT_VERSION",
    "META",
    "OPTIMIZER",
    "OPTIMIZER_META",
    "STATE",
    "WEIGHTS",
    "CheckpointError",
    "CheckpointMeta",
    "DatasetInfo",
    "ModelMeta",
    "load_checkpoint",
    "load_model",
    "load_optimizer",
    "load_state_tensors",
    "load_weights",
    "model_signature",
    "read_meta",
    "resolve_checkpoint",
    "save_checkpoint",
]

log = logging.getLogger(__name__)


@dataclass
class CheckpointMeta(ModelMeta):
    """``ModelMeta`` plus the complete ``TrainConfig`` the checkpoint was trained with."""

    config: TrainConfig | None = None

    @property
    def has_optimizer(self) -> bool:
        return OPTIMIZER in self.raw.get("files", {})


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, allow_nan=True) + "\n")


def _commit_dir(tmp: Path, final: Path) -> None:
    """Move the finished folder ``tmp`` onto ``final``, keeping the old one until it is done.

    If the process dies between the two renames, ``final`` is missing and ``.old-<name>`` holds
    the previous checkpoint; ``resolve_checkpoint`` falls back to it.
    """
    old = final.parent / f".old-{final.name}"
    if final.exists():
        if old.exists():
            shutil.rmtree(old)
        os.replace(final, old)
    os.replace(tmp, final)
    with contextlib.suppress(OSError):
        _fsync(final.parent)
    if old.exists():
        shutil.rmtree(old)


def _flatten_optimizer(
    optimizer: torch.optim.Optimizer, names: list[str]
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    sd = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, Any] = {}
    for pid, pstate in sd["state"].items():
        for key, value in pstate.items():
            if isinstance(value, torch.Tensor):
                tensors[f"{pid}.{key}"] = value.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{key}"] = value
    meta = {
        "class": type(optimizer).__name__,
        "param_groups": sd["param_groups"],
        "scalars": scalars,
        "param_names": names,
    }
    return tensors, meta


def save_checkpoint(
    path: str | Path,
    model: nn.Module,
    cfg: TrainConfig,
    dataset: DatasetInfo,
    *,
    step: int,
    epoch: int,
    metrics: Mapping[str, float] | None = None,
    optimizer: torch.optim.Optimizer | None = None,
    state: Mapping[str, Any] | None = None,
    state_tensors: Mapping[str, torch.Tensor] | None = None,
) -> Path:
    """Write a checkpoint folder atomically; return its path.

    ``optimizer``, ``state`` (JSON-able loop state) and ``state_tensors`` (RNG states) are what
    an exact resume needs; a weights-only checkpoint (such as ``best``) leaves them out.
    """
    path = Path(path)
    if isinstance(model, DistributedDataParallel):
        model = model.module
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    weights = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{path.name}-", dir=path.parent))
    except OSError as e:
        raise unwritable(path, e) from e
    try:
        with named_write(path, tmp):  # a full disk: one OSError naming the checkpoint
            _write_checkpoint_files(
                tmp,
                path,
                model,
                weights,
                cfg,
                dataset,
                step,
                epoch,
                metrics,
                optimizer,
                state,
                state_tensors,
            )
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def _write_checkpoint_files(
    tmp: Path,
    path: Path,
    model: nn.Module,
    weights: dict[str, torch.Tensor],
    cfg: TrainConfig,
    dataset: DatasetInfo,
    step: int,
    epoch: int,
    metrics: Mapping[str, float] | None,
    optimizer: torch.optim.Optimizer | None,
    state: Mapping[str, Any] | None,
    state_tensors: Mapping[str, torch.Tensor] | None,
) -> None:
    """Fill the temporary folder ``tmp`` with the checkpoint's files, then commit it to ``path``."""
    files = [WEIGHTS, CONFIG]
    save_file(weights, tmp / WEIGHTS)
    (tmp / CONFIG).write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    if optimizer is not None:
        names = [n for n, _ in model.named_parameters()]
        tensors, meta = _flatten_optimizer(optimizer, names)
        save_file(tensors, tmp / OPTIMIZER)
        _write_json(tmp / OPTIMIZER_META, meta)
        files += [OPTIMIZER, OPTIMIZER_META]
    if state_tensors is not None:
        rng = {k: v.detach().cpu().contiguous() for k, v in state_tensors.items()}
        save_file(rng, tmp / STATE)
        files.append(STATE)
    record = {}
    for name in files:
        _fsync(tmp / name)
        record[name] = {"bytes": (tmp / name).stat().st_size, "sha256": sha256_file(tmp / name)}
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mtgnav_version": mtgnav.__version__,
        "config": to_dict(cfg),
        "dataset": dataset.to_json(),
        "step": int(step),
        "epoch": int(epoch),
        "metrics": {k: float(v) for k, v in (metrics or {}).items()},
        "model_signature": model_signature(weights),
        "num_parameters": int(sum(p.numel() for p in model.parameters())),
        "state": dict(state or {}),
        "files": record,
    }
    _write_json(tmp / META, meta)
    _fsync(tmp / META)
    _commit_dir(tmp, path)


def _train_meta(meta: ModelMeta) -> CheckpointMeta:
    where = meta.path / META
    try:
        cfg = from_dict(TrainConfig, meta.raw["config"], where=f"{where} config")
    except (ConfigError, TypeError, ValueError) as e:
        raise CheckpointError(f"{where}: {e}") from e
    fields = {f.name: getattr(meta, f.name) for f in dataclasses.fields(meta)}
    return CheckpointMeta(**fields, config=cfg)


def read_meta(path: str | Path, verify: bool = True) -> CheckpointMeta:
    """Parse and check ``checkpoint.json`` with its training config; with ``verify``, also
    check every file's checksum."""
    return _train_meta(read_model_meta(path, verify=verify))


def load_weights(model: nn.Module, path: str | Path, verify: bool = True) -> CheckpointMeta:
    """Load a checkpoint's weights into ``model``, refusing those of another architecture."""
    meta = read_meta(path, verify=verify)
    load_weights_into(model, meta.path)
    return meta


def load_optimizer(optimizer: torch.optim.Optimizer, model: nn.Module, path: str | Path) -> None:
    """Restore the optimiser state saved with a checkpoint (parameters matched by name)."""
    folder = resolve_checkpoint(path)
    meta_path = folder / OPTIMIZER_META
    if not meta_path.is_file():
        raise CheckpointError(f"{meta_path}: missing; this checkpoint cannot resume training")
    meta = safe_load.load_json(meta_path, CheckpointError)
    if not isinstance(meta, dict):
        raise CheckpointError(f"{meta_path}: expected a JSON object")
    names = [n for n, _ in model.named_parameters()]
    if meta.get("param_names") != names or meta.get("class") != type(optimizer).__name__:
        raise CheckpointError(
            f"{meta_path}: saved for {meta.get('class')} over other parameters; cannot restore "
            f"into {type(optimizer).__name__}"
        )
    state: dict[int, dict[str, Any]] = {}
    for key, value in read_tensors(folder / OPTIMIZER).items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value
    for key, value in meta["scalars"].items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value
    try:
        optimizer.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
    except (KeyError, ValueError) as e:
        raise CheckpointError(f"{meta_path}: optimiser state does not fit: {e}") from e


def load_state_tensors(path: str | Path) -> dict[str, torch.Tensor]:
    """The RNG-state tensors saved with a checkpoint."""
    return read_tensors(resolve_checkpoint(path) / STATE)


def load_checkpoint(
    path: str | Path, device: str | torch.device = "cpu"
) -> tuple[nn.Module, TrainConfig, CheckpointMeta]:
    """``models.checkpoint.load_model`` plus the run's training config.

    Returns ``(model in eval mode on device, its TrainConfig, CheckpointMeta)``.
    """
    model, meta = load_model(path, device)
    full = _train_meta(meta)
    return model, full.config, full
