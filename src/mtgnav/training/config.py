"""The training configuration: one typed dataclass nesting the model and loss configs.

A ``variant`` names a preset (``cvae``, ``dlow``, ``mtg1``, ``mtg``) whose model and loss
configs are the defaults; a YAML file or ``key.path=value`` overrides change only the fields
they name. The complete config is saved beside every checkpoint, so a run can be rebuilt from
its checkpoint alone.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mtgnav import safe_load
from mtgnav.config import ConfigError, apply_overrides, from_dict, read_yaml, to_dict
from mtgnav.models.checkpoint import V1_MODEL_FIELDS
from mtgnav.models.config import PRESETS, LossConfig, ModelConfig
from mtgnav.training.augment import AugmentConfig

DEFAULT_VARIANT = "mtg"

# Bounds of TrainConfig's sizes and counts (a config is untrusted input), checked before any
# batch, worker or step is allocated.
MAX_BATCH_SIZE = 65_536
MAX_WORKERS = 256  # DataLoader processes
MAX_EPOCHS = 1_000_000
MAX_STEPS = 1_000_000_000


def _preset(name: str) -> tuple[ModelConfig, LossConfig]:
    if name not in PRESETS:
        raise ConfigError(f"unknown variant {name!r}; choose one of {sorted(PRESETS)}")
    model, loss = PRESETS[name]
    return copy.deepcopy(model), copy.deepcopy(loss)


@dataclass
class TrainConfig:
    """Everything a training run needs; units in comments."""

    # What to train on and where to write.
    variant: str = DEFAULT_VARIANT
    data: str = ""  # dataset folder (holds manifest.json)
    out: str = "runs/mtg"  # run folder: config, metrics.csv, checkpoints/{last,best}
    init_from: str | None = None  # checkpoint folder whose weights start a fine-tuning run

    # How long.
    epochs: int = 100
    max_steps: int | None = None  # stop after this many optimiser steps in total
    max_minutes: float | None = None  # budget of training time [min], summed over resumes

    # Optimisation (AdamW). cosine: lr decays to lr_min at the last step (max_steps, else all
    # epochs); worth +0.13 memorised coverage with ADE over the constant rate at 3,000 steps
    # (docs/memorisation.md), which oscillates instead of settling.
    batch_size: int = 32
    lr: float = 1e-3
    lr_schedule: Literal["constant", "cosine"] = "cosine"
    lr_min: float = 1e-5
    weight_decay: float = 1e-4
    grad_clip: float | None = 10.0  # max global gradient norm; None disables clipping
    explode_threshold: float = 1e6  # a loss above this (or a non-finite one) stops the run
    seed: int = 0

    # Hardware and bookkeeping.
    device: str = "auto"  # 'auto' (cuda if available, else cpu), 'cpu', 'cuda', 'cuda:1', ...
    num_workers: int = 0
    val_every: int = 1  # [epochs]
    log_every: int = 20  # [steps] between metrics.csv rows
    checkpoint_every: int = 0  # [steps] between 'last' checkpoints; 0: only at epoch ends
    progress: bool = True  # tqdm progress bars
    tensorboard: bool = True  # also log to TensorBoard when it is installed

    model: ModelConfig = field(default_factory=lambda: _preset(DEFAULT_VARIANT)[0])
    loss: LossConfig = field(default_factory=lambda: _preset(DEFAULT_VARIANT)[1])
    # Train-time augmentation of the training batches (never validation); configs saved
    # before it existed load with these defaults.
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def lr_at(self, step: int, total: int) -> float:
        """Learning rate of optimiser step ``step`` (0-based) of ``total``."""
        if self.lr_schedule == "constant" or total <= 1:
            return self.lr
        frac = min(step / (total - 1), 1.0)
        lo = min(self.lr_min, self.lr)
        return lo + 0.5 * (self.lr - lo) * (1.0 + math.cos(math.pi * frac))

    def __post_init__(self) -> None:
        _preset(self.variant)
        for name, bound in (
            ("batch_size", MAX_BATCH_SIZE),
            ("num_workers", MAX_WORKERS),
            ("epochs", MAX_EPOCHS),
            ("max_steps", MAX_STEPS),
            ("val_every", MAX_EPOCHS),
            ("log_every", MAX_STEPS),
            ("checkpoint_every", MAX_STEPS),
        ):
            value = getattr(self, name)
            if value is not None and value > bound:
                raise ConfigError(f"TrainConfig.{name} {value:,} exceeds the bound {bound:,}")
        for name in ("epochs", "batch_size", "val_every", "log_every"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("num_workers", "checkpoint_every"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ConfigError(f"max_steps must be >= 1 or null, got {self.max_steps}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ConfigError(f"max_minutes must be > 0 or null, got {self.max_minutes}")
        if not self.lr > 0:
            raise ConfigError(f"lr must be > 0, got {self.lr}")
        if not self.lr_min > 0:
            raise ConfigError(f"lr_min must be > 0, got {self.lr_min}")
        if not self.weight_decay >= 0:
            raise ConfigError(f"weight_decay must be >= 0, got {self.weight_decay}")
        if self.grad_clip is not None and not self.grad_clip > 0:
            raise ConfigError(f"grad_clip must be > 0 or null, got {self.grad_clip}")
        if not self.explode_threshold > 0:
            raise ConfigError(f"explode_threshold must be > 0, got {self.explode_threshold}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ConfigError(f"device must be auto, cpu, cuda or cuda:N, got {self.device!r}")


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """Recursively overlay ``update`` on ``base`` (mappings merge, everything else replaces)."""
    out = dict(base)
    for k, v in update.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _variant_of(data: dict[str, Any], overrides: list[str]) -> str:
    variant = data.get("variant", DEFAULT_VARIANT)
    for item in overrides:
        key, _, raw = item.partition("=")
        if key.strip() == "variant":
            variant = safe_load.loads_yaml(raw, f"override {item!r}", ConfigError)
    if not isinstance(variant, str):
        raise ConfigError(f"variant must be a string, got {variant!r}")
    return variant


def train_config_from_data(
    data: dict[str, Any], overrides: list[str] | None = None, where: str = "TrainConfig"
) -> TrainConfig:
    """Build a TrainConfig from (partial) plain data: preset of its variant, then data, then
    overrides. Unknown keys anywhere raise a ConfigError naming them."""
    overrides = list(overrides or [])
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    variant = _variant_of(data, overrides)
    model, loss = _preset(variant)
    base = {
        "variant": variant,
        "model": to_dict(model),
        "loss": to_dict(loss),
        "augment": to_dict(AugmentConfig()),  # so ``augment.enabled=false`` overrides apply
    }
    merged = apply_overrides(_merge(base, copy.deepcopy(data)), overrides)
    model_data = merged.get("model")
    moved = sorted(set(model_data) & set(V1_MODEL_FIELDS)) if isinstance(model_data, dict) else []
    if moved:
        spec, name = V1_MODEL_FIELDS[moved[0]]
        raise ConfigError(
            f"{where}: model.{moved[0]} is not a model setting: the model is built for the "
            f"dataset's {spec}.{name} (stored in its manifest); build the dataset with "
            f"--set {spec}.{name}=... instead"
        )
    return from_dict(TrainConfig, merged, where=where)


def load_train_config(path: str | Path, overrides: list[str] | None = None) -> TrainConfig:
    """Load a (possibly partial) training YAML; model and loss default to its variant's preset.

    A complete file (such as the ``config.yaml`` saved beside a checkpoint) also loads with the
    generic ``mtgnav.config.load_yaml(TrainConfig, path, overrides)``.
    """
    return train_config_from_data(read_yaml(path), overrides, where=str(path))


def config_for_variant(name: str, **overrides: Any) -> TrainConfig:
    """The default TrainConfig of variant ``name`` with top-level fields replaced.

    ``model`` and ``loss`` may be given as configs (used as they are) or as dicts of the fields
    to change in the preset, e.g. ``config_for_variant("mtg", epochs=3, model={"k": 5})``.
    """
    data: dict[str, Any] = {"variant": name}
    for key, value in overrides.items():
        data[key] = to_dict(value) if dataclasses.is_dataclass(value) else value
    return train_config_from_data(data, where=f"config_for_variant({name!r})")
