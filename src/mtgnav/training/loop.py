"""The training loop: AdamW, per-epoch validation, CSV/TensorBoard logs, exact resume, DDP
(the set-up in ``distributed``, the RNG states in ``rng``, the logs in ``logs``).

A run folder (``TrainConfig.out``) holds::

    config.yaml          the complete TrainConfig of the run
    metrics.csv          step, epoch, minutes, train/<loss terms>, val/<loss terms and metrics>
    tensorboard/         the same scalars, when TensorBoard is installed
    checkpoints/last/    the newest state, with optimiser and RNG states for ``resume``
    checkpoints/best/    the weights with the highest validation coverage rate (per frame)

Resuming restores weights, optimiser, position (epoch, batch within it, step) and the RNG
states of every rank; the epoch's sample order is a function of (seed, epoch), so a resumed run
replays exactly the batches a straight run would have seen. Started by ``torchrun`` (env
``WORLD_SIZE`` > 1) it trains with DistributedDataParallel: gloo on CPU, NCCL on CUDA, and only
rank 0 writes files.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, Dataset, DistributedSampler
from tqdm import tqdm

from mtgnav.config import ConfigError, load_yaml, save_yaml, to_dict
from mtgnav.data.dataset import collate
from mtgnav.errors import MtgnavError
from mtgnav.metrics_torch import coverage_rate, local_non_traversable
from mtgnav.models import compute_loss, make_model
from mtgnav.models.checkpoint import require_specs
from mtgnav.models.losses import head_metrics
from mtgnav.spec import spec_mismatch
from mtgnav.training.augment import augment_batch, augment_seed
from mtgnav.training.checkpoint import (
    CheckpointError,
    DatasetInfo,
    load_optimizer,
    load_state_tensors,
    load_weights,
    read_meta,
    save_checkpoint,
)
from mtgnav.training.config import TrainConfig, load_train_config, train_config_from_data
from mtgnav.training.distributed import Dist, any_rank, init_distributed, sum_ranks
from mtgnav.training.logs import MetricsLog
from mtgnav.training.rng import gather_rng, seed_all, set_rng
from mtgnav.world.localgrid import LocalGridConfig

log = logging.getLogger(__name__)

StepCallback = Callable[[int, nn.Module], None]


class TrainingDiverged(MtgnavError, RuntimeError):
    """The loss or the gradients became non-finite or exceeded ``explode_threshold``."""


@dataclass
class TrainResult:
    """Outcome of ``train``: where the checkpoints are and how the run ended."""

    out: Path
    last: Path
    best: Path | None
    step: int
    epoch: int  # completed epochs
    stopped: str  # 'epochs', 'max_steps' or 'max_minutes'
    minutes: float  # training time, summed over resumes
    metrics: dict[str, float] = field(default_factory=dict)  # last validation
    best_coverage: float | None = None
    model: nn.Module | None = field(default=None, repr=False)  # trained model (unwrapped)

    def summary(self) -> str:
        """One line for the end of ``mtgnav train``."""
        why = {"epochs": "all epochs done", "max_steps": "max_steps reached"}.get(
            self.stopped, "max_minutes reached"
        )
        text = (
            f"finished {self.out}: {self.step} steps, {self.epoch} epochs, "
            f"{self.minutes:.1f} min ({why}); last: {self.last}"
        )
        if self.best is not None and self.best_coverage is not None:
            return text + f"; best: {self.best} (val coverage {self.best_coverage:.3f})"
        return text + "; no best checkpoint (the dataset has no val split to select one)"


# ---------------------------------------------------------------------------------------------
# Validation metrics (the evaluation package has the full set).


def trajectory_metrics(
    trajectories: torch.Tensor,
    gt_paths: torch.Tensor,
    gt_mask: torch.Tensor,
    dist_field: torch.Tensor,
    grid: LocalGridConfig,
) -> dict[str, torch.Tensor]:
    """Sums behind Table I's coverage and non-traversable rates over one batch.

    trajectories (B, K, T, 2) and gt_paths (B, G, T', 2) in the robot frame [m]; gt_mask (B, G);
    dist_field (B, H, W) signed distance to non-traversable ground [m] on ``grid``. Returns
    ``coverage``/``n_gt_frames``: the coverage rate of each frame (mean over its valid
    ground-truth paths of exp(-min_k d_h), d_h the average Hausdorff distance) summed over the
    frames with ground truth, and how many those are; ``nontraversable``: the non-traversable
    rate of each frame (mean over K of the share of each path's length, from the robot through
    its waypoints, on cells with distance <= 0 or off the grid) summed over the B frames. Both
    follow ``mtgnav.metrics`` (torch twins in ``mtgnav.metrics_torch``), so the mean over frames
    is Table I's number up to the map being seen through the local grid.
    """
    traj = trajectories.float()
    per_frame = coverage_rate(gt_paths.float(), traj, gt_mask)  # (B,), NaN without ground truth
    has_gt = ~torch.isnan(per_frame)
    nontraversable = local_non_traversable(traj, dist_field, grid.frame)  # (B,)
    return {
        "coverage": per_frame[has_gt].sum(),
        "n_gt_frames": has_gt.sum().to(per_frame.dtype),
        "nontraversable": nontraversable.sum(),
    }


# ---------------------------------------------------------------------------------------------
# Training.


def _to_device(batch: Mapping[str, Any], device: torch.device) -> dict[str, Any]:
    return {
        k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v
        for k, v in batch.items()
    }


def validate(
    model: nn.Module,
    loader: Iterable[Mapping[str, Any]],
    cfg: TrainConfig,
    grid: LocalGridConfig,
    device: torch.device,
    dst: Dist | None = None,
    loss_keys: Iterable[str] = (),
) -> dict[str, float]:
    """Validation loss terms and metrics over ``loader`` (summed over ranks when distributed).

    Generation is deterministic (eval mode, fixed noise: ``model(batch, sample=False)``), so the
    numbers depend only on the weights and no RNG stream is consumed. ``loss_keys`` lists the
    loss terms up front, so that a rank without validation samples still joins the sum.
    """
    dst = dst or Dist()
    was_training = model.training
    model.eval()
    names = ["coverage", "n_gt_frames", "nontraversable", "n_samples"]
    head_grid = getattr(model, "head_grid", None)
    if head_grid is not None:
        names += ["head_intersection", "head_union"]
    sums = {k: torch.zeros((), dtype=torch.float64) for k in names}
    sums.update({f"loss/{k}": torch.zeros((), dtype=torch.float64) for k in loss_keys})
    with torch.no_grad():
        for raw in loader:
            batch = _to_device(raw, device)
            out = model(batch, sample=False)
            _, logs = compute_loss(out, batch, cfg.loss, grid)
            n = float(batch["gt_paths"].shape[0])
            parts = trajectory_metrics(
                out.trajectories, batch["gt_paths"], batch["gt_mask"], batch["dist_field"], grid
            )
            if out.traversability is not None and head_grid is not None:
                parts.update(head_metrics(out.traversability, batch["dist_field"], head_grid))
            parts.update({f"loss/{k}": torch.tensor(float(v) * n) for k, v in logs.items()})
            parts["n_samples"] = torch.tensor(n)
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v.detach().to("cpu", torch.float64)
    model.train(was_training)
    total = sum_ranks(sums, dst, device)
    if total["n_samples"] == 0:
        return {}
    metrics = {k[5:]: v / total["n_samples"] for k, v in total.items() if k.startswith("loss/")}
    metrics["coverage"] = total["coverage"] / max(total["n_gt_frames"], 1.0)  # mean per frame
    metrics["nontraversable"] = total["nontraversable"] / total["n_samples"]
    if head_grid is not None:
        metrics["head_iou"] = total["head_intersection"] / max(total["head_union"], 1.0)
    return metrics


def _open_datasets(cfg: TrainConfig) -> tuple[Dataset, Dataset]:
    from mtgnav.data.dataset import MTGDataset

    if not cfg.data:
        raise ConfigError("data: set the dataset folder (data=PATH)")
    return MTGDataset(cfg.data, "train"), MTGDataset(cfg.data, "val")


def _config_changes(saved: Any, now: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, saved value, new value) of every field that differs."""
    if isinstance(saved, dict) and isinstance(now, dict):
        changes = []
        for k in sorted(set(saved) | set(now)):
            changes += _config_changes(saved.get(k), now.get(k), f"{prefix}{k}.")
        return changes
    return [] if saved == now else [(prefix[:-1], saved, now)]


class _Trainer:
    """State of one run; ``train`` drives it."""

    def __init__(
        self,
        cfg: TrainConfig,
        resume: bool,
        datasets: tuple[Dataset, Dataset] | None,
        on_step: StepCallback | None,
        dst: Dist,
        device: torch.device,
    ):
        self.cfg = cfg
        self.on_step = on_step
        self.out = Path(cfg.out)
        self.last_path = self.out / "checkpoints" / "last"
        self.best_path = self.out / "checkpoints" / "best"
        self.dst, self.device = dst, device
        self.logger: MetricsLog | None = None
        self.train_ds, self.val_ds = datasets if datasets is not None else _open_datasets(cfg)
        self.info = DatasetInfo.of(self.train_ds)
        self.grid = self.info.grid

        seed_all(cfg.seed)  # the same initial weights on every rank
        val_info = DatasetInfo.of(self.val_ds)
        for mine, theirs in ((self.info.task, val_info.task), (self.info.sensor, val_info.sensor)):
            if (msg := spec_mismatch(mine, theirs, "train vs val split")) is not None:
                raise ConfigError(f"{cfg.data or 'the datasets given'}: {msg}")
        # K, T and everything the model sees come from the dataset's specs, never the config.
        self.model = make_model(cfg.model, self.info.sensor, self.info.task, self.grid)
        self.model = self.model.to(self.device)
        self.optimizer = torch.optim.AdamW(
            self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
        )
        self.step = 0
        self.epoch = 0  # epochs completed; the current one has index self.epoch
        self.batch_in_epoch = 0
        self.minutes_before = 0.0
        self.best_coverage: float | None = None
        self.metrics: dict[str, float] = {}
        self.last_saved: int | None = None
        self.loss_keys: list[str] = []
        self.pending: dict[str, float] = {}  # train losses summed since the last metrics row
        self.n_pending = 0
        self.sampler = DistributedSampler(
            self.train_ds,
            num_replicas=self.dst.world,
            rank=self.dst.rank,
            shuffle=True,
            seed=cfg.seed,
        )
        per_rank = len(self.sampler)
        # A partial last batch is dropped, unless it is the only one.
        self.drop_last = per_rank >= cfg.batch_size
        self.n_batches = per_rank // cfg.batch_size if self.drop_last else min(per_rank, 1)
        if self.n_batches == 0:
            raise ConfigError(f"the training split of {cfg.data or 'the dataset'} is empty")
        if len(self.val_ds) == 0 and self.dst.main:
            log.warning(
                "%s has no val split: no validation and no best checkpoint; the result is "
                "checkpoints/last (build 3 or more worlds for train, val and test)",
                cfg.data or "the dataset",
            )

        rng = None
        if resume:
            rng = self._resume()
        else:
            if self.last_path.exists() or (self.out / "checkpoints" / ".old-last").exists():
                raise ConfigError(
                    f"{self.out} already holds a run; resume it (--resume) or choose another out"
                )
            if cfg.init_from:
                meta = read_meta(cfg.init_from)
                require_specs(meta.dataset, meta.path, self.info.task, self.info.sensor, "data")
                meta = load_weights(self.model, cfg.init_from, verify=False)
                log.info("initialised weights from %s (step %d)", meta.path, meta.step)
        self._set_rank_rng(rng)
        self.ddp = (
            DistributedDataParallel(
                self.model, device_ids=[self.device.index] if self.device.type == "cuda" else None
            )
            if self.dst.world > 1
            else None
        )
        if self.dst.main:
            self.out.mkdir(parents=True, exist_ok=True)
            save_yaml(cfg, self.out / "config.yaml")
        self.logger = MetricsLog(
            self.out, self.dst.main, cfg.tensorboard, self.step if resume else None
        )
        self.t0 = time.monotonic()

    def _resume(self) -> dict[str, torch.Tensor]:
        try:
            meta = read_meta(self.last_path)
        except CheckpointError as e:
            raise CheckpointError(f"cannot resume the run in {self.out}: {e}") from e
        changes = _config_changes(to_dict(meta.config), to_dict(self.cfg))
        text = {key: f"{key}: {a!r} -> {b!r}" for key, a, b in changes}
        fixed = [t for key, t in text.items() if key.split(".")[0] in ("model", "loss", "variant")]
        if fixed:
            raise CheckpointError(
                f"{meta.path}: cannot resume with another model or loss: {'; '.join(fixed)}"
            )
        if changes and self.dst.main:
            log.warning(
                "resuming %s with changed settings: %s", meta.path, "; ".join(text.values())
            )
        if meta.dataset.manifest_id != self.info.manifest_id:
            raise CheckpointError(
                f"{meta.path} was trained on dataset {meta.dataset.manifest_id}; "
                f"{self.cfg.data or 'the dataset given'} is {self.info.manifest_id}"
            )
        state = meta.state
        self.step, self.epoch = meta.step, meta.epoch
        self.batch_in_epoch = int(state.get("batch_in_epoch", 0))
        layout = (state.get("world_size"), state.get("batch_size"), state.get("n_batches"))
        if self.batch_in_epoch and layout != (self.dst.world, self.cfg.batch_size, self.n_batches):
            raise CheckpointError(
                f"{meta.path} stopped inside an epoch with (world size, batch size, batches) "
                f"{layout}; resume it with the same, not "
                f"{(self.dst.world, self.cfg.batch_size, self.n_batches)}"
            )
        self.minutes_before = float(state.get("minutes", 0.0))
        self.best_coverage = state.get("best_coverage")
        self.pending = dict(state.get("log_pending", {}))
        self.n_pending = int(state.get("log_pending_steps", 0))
        self.metrics = dict(meta.metrics)
        self.last_saved = self.step
        load_weights(self.model, meta.path, verify=False)
        load_optimizer(self.optimizer, self.model, meta.path)
        for group in self.optimizer.param_groups:  # a changed lr / weight_decay applies now
            group["lr"], group["weight_decay"] = self.cfg.lr, self.cfg.weight_decay
        if self.dst.main:
            log.info("resuming %s at step %d (epoch %d)", meta.path, self.step, self.epoch + 1)
        return load_state_tensors(meta.path)

    def _set_rank_rng(self, rng: Mapping[str, torch.Tensor] | None) -> None:
        """Give each rank its own stream: restored on resume, else seeded by rank."""
        prefix = f"rank{self.dst.rank}."
        mine = {k[len(prefix) :]: v for k, v in (rng or {}).items() if k.startswith(prefix)}
        if mine:
            set_rng(mine, self.device)
        else:
            if rng is not None:
                log.warning("no saved RNG state for rank %d; reseeding it", self.dst.rank)
            seed_all(self.cfg.seed + 1 + self.dst.rank + 1_000_003 * self.step)

    def _row(self) -> dict[str, Any]:
        """Step, fractional epoch and minutes: the first columns of a metrics.csv row."""
        progress = self.epoch + self.batch_in_epoch / self.n_batches
        return {"step": self.step, "epoch": round(progress, 4), "minutes": self.minutes}

    @property
    def minutes(self) -> float:
        return self.minutes_before + (time.monotonic() - self.t0) / 60.0

    def _loader(self, dataset: Dataset, indices: list[int], worker_seed: int, drop: bool):
        # The order is ``indices``; the generator only seeds the workers (and keeps the loader
        # from drawing on the global RNG, which would shift the model's noise on resume).
        generator = torch.Generator().manual_seed(worker_seed)
        return DataLoader(
            dataset,
            batch_size=self.cfg.batch_size,
            sampler=indices,
            collate_fn=collate,
            num_workers=self.cfg.num_workers,
            drop_last=drop,
            generator=generator,
            pin_memory=self.device.type == "cuda",
        )

    def _val_loader(self):
        if len(self.val_ds) == 0:
            return None
        indices = list(range(self.dst.rank, len(self.val_ds), self.dst.world))
        return self._loader(self.val_ds, indices, self.cfg.seed, drop=False)

    def _save_last(self) -> None:
        rng = gather_rng(self.dst, self.device)  # collective: every rank calls it
        if self.dst.main:
            save_checkpoint(
                self.last_path,
                self.model,
                self.cfg,
                self.info,
                step=self.step,
                epoch=self.epoch,
                metrics=self.metrics,
                optimizer=self.optimizer,
                state={
                    "batch_in_epoch": self.batch_in_epoch,
                    "n_batches": self.n_batches,
                    "batch_size": self.cfg.batch_size,
                    "world_size": self.dst.world,
                    "minutes": self.minutes,
                    "best_coverage": self.best_coverage,
                    "log_pending": self.pending,
                    "log_pending_steps": self.n_pending,
                },
                state_tensors=rng,
            )
        self.last_saved = self.step

    def _validate(self) -> None:
        loader = self._val_loader()
        if loader is None:
            return
        self.metrics = validate(
            self.model, loader, self.cfg, self.grid, self.device, self.dst, self.loss_keys
        )
        if not self.metrics:
            return
        cov = self.metrics["coverage"]
        row = self._row()
        row.update({f"val/{k}": v for k, v in self.metrics.items()})
        self.logger.write(row, self.loss_keys)
        if self.dst.main:
            log.info(
                "epoch %d step %d: val loss %.4g coverage %.3f nontraversable %.3f",
                self.epoch,
                self.step,
                self.metrics.get("total", float("nan")),
                cov,
                self.metrics["nontraversable"],
            )
        if self.best_coverage is None or cov > self.best_coverage:
            self.best_coverage = cov
            if self.dst.main:
                save_checkpoint(
                    self.best_path,
                    self.model,
                    self.cfg,
                    self.info,
                    step=self.step,
                    epoch=self.epoch,
                    metrics=self.metrics,
                )

    def _diverged(self, what: str) -> TrainingDiverged:
        where = (
            f"{self.last_path} (step {self.last_saved}) is the last good checkpoint"
            if self.last_saved is not None
            else "no checkpoint had been written yet"
        )
        return TrainingDiverged(
            f"training stopped at step {self.step + 1} (epoch {self.epoch + 1}): {what}; {where}"
        )

    def _augment(self, batch: dict[str, Any]) -> dict[str, Any]:
        """A training batch with ``cfg.augment``'s sensor artefacts. Its own generator, seeded by
        (seed, rank, step), leaves the global RNG (the model's noise) alone and makes a resumed
        run augment each step as the unbroken run did."""
        aug = self.cfg.augment
        if not aug.active:
            return batch
        gen = torch.Generator().manual_seed(augment_seed(self.cfg.seed, self.dst.rank, self.step))
        return augment_batch(batch, aug, gen, self.info.sensor.azimuth_resolution_deg)

    def _train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        net = self.ddp or self.model
        out = net(batch)
        loss, logs = compute_loss(out, batch, self.cfg.loss, self.grid)
        value = float(loss.detach())
        bad = not math.isfinite(value) or value > self.cfg.explode_threshold
        if any_rank(bad, self.dst, self.device):
            raise self._diverged(
                f"loss is {value:.6g} (explode_threshold {self.cfg.explode_threshold:g})"
                if bad
                else "the loss exploded on another rank"
            )
        total = self.cfg.max_steps or self.cfg.epochs * self.n_batches
        for group in self.optimizer.param_groups:
            group["lr"] = self.cfg.lr_at(self.step, total)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        clip = self.cfg.grad_clip if self.cfg.grad_clip is not None else float("inf")
        norm = float(torch.nn.utils.clip_grad_norm_(self.model.parameters(), clip))
        if not math.isfinite(norm):
            raise self._diverged(f"gradient norm is {norm} (loss {value:.6g})")
        self.optimizer.step()
        return {"total": value, **{k: float(v) for k, v in logs.items() if k != "total"}}

    def run(self) -> TrainResult:
        cfg = self.cfg
        stopped: str | None = None
        while stopped is None:
            if self.epoch >= cfg.epochs:
                stopped = "epochs"
                break
            if cfg.max_steps is not None and self.step >= cfg.max_steps:
                stopped = "max_steps"
                break
            self.sampler.set_epoch(self.epoch)
            order = list(self.sampler)[self.batch_in_epoch * cfg.batch_size :]
            seed = cfg.seed * 7919 + self.epoch
            loader = self._loader(self.train_ds, order, seed, self.drop_last)
            bar = tqdm(
                loader,
                total=self.n_batches - self.batch_in_epoch,
                desc=f"epoch {self.epoch + 1}/{cfg.epochs}",
                disable=not (self.dst.main and cfg.progress),
                leave=False,
                dynamic_ncols=True,
            )
            for raw in bar:
                logs = self._train_step(self._augment(_to_device(raw, self.device)))
                self.step += 1
                self.batch_in_epoch += 1
                if not self.loss_keys:
                    self.loss_keys = sorted(logs)
                for k, v in logs.items():
                    self.pending[k] = self.pending.get(k, 0.0) + v
                self.n_pending += 1
                bar.set_postfix(loss=f"{logs['total']:.4g}", refresh=False)
                if self.step % cfg.log_every == 0:
                    row = self._row()
                    row.update({f"train/{k}": v / self.n_pending for k, v in self.pending.items()})
                    self.logger.write(row, self.loss_keys)
                    self.pending, self.n_pending = {}, 0
                epoch_end = self.batch_in_epoch >= self.n_batches
                if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0 and not epoch_end:
                    self._save_last()
                if self.on_step is not None:
                    self.on_step(self.step, self.model)
                if cfg.max_steps is not None and self.step >= cfg.max_steps:
                    stopped = "max_steps"
                elif cfg.max_minutes is not None and self.minutes >= cfg.max_minutes:
                    stopped = "max_minutes"
                if any_rank(stopped is not None, self.dst, self.device):
                    stopped = stopped or "max_minutes"
                    break
            bar.close()
            validated = False
            if self.batch_in_epoch >= self.n_batches:
                self.epoch += 1
                self.batch_in_epoch = 0
                if self.epoch % cfg.val_every == 0 or self.epoch >= cfg.epochs:
                    self._validate()
                    validated = True
            if stopped is not None and not validated:
                self._validate()
                validated = True
            if validated or self.last_saved != self.step:
                self._save_last()
        return TrainResult(
            out=self.out,
            last=self.last_path,
            best=self.best_path if self.best_path.exists() else None,
            step=self.step,
            epoch=self.epoch,
            stopped=stopped,
            minutes=self.minutes,
            metrics=dict(self.metrics),
            best_coverage=self.best_coverage,
            model=self.model,
        )

    def close(self) -> None:
        if self.logger is not None:
            self.logger.close()


def train(
    cfg: TrainConfig,
    resume: bool = False,
    *,
    datasets: tuple[Dataset, Dataset] | None = None,
    on_step: StepCallback | None = None,
) -> TrainResult:
    """Train ``cfg.model`` on ``cfg.data`` (or the given (train, val) datasets) into ``cfg.out``.

    ``resume`` continues from ``<out>/checkpoints/last`` exactly where it stopped. Stops after
    ``epochs``, ``max_steps`` or ``max_minutes``, whichever comes first, having saved ``last``
    (and ``best`` whenever the validation coverage improved). A non-finite or exploding loss or
    gradient raises ``TrainingDiverged`` without touching the last good checkpoint.
    ``on_step(step, model)`` is called on every rank after every optimiser step.
    """
    dst, device = init_distributed(cfg)
    trainer = None
    try:
        trainer = _Trainer(cfg, resume, datasets, on_step, dst, device)
        return trainer.run()
    finally:
        if trainer is not None:
            trainer.close()
        if dst.created and dist.is_initialized():
            dist.destroy_process_group()


def train_from_args(
    config_path: str | None,
    variant: str | None = None,
    overrides: list[str] | None = None,
    resume: bool = False,
) -> TrainResult:
    """What ``mtgnav train [--config FILE] [--variant NAME] [--resume] [key=value ...]`` runs.

    Without a config file, a resumed run starts from the ``config.yaml`` of its run folder
    (``out=...`` among the overrides names it), so ``--resume out=runs/x`` is enough.
    """
    overrides = list(overrides or [])
    if variant is not None:
        overrides.insert(0, f"variant={variant}")
    if config_path is not None:
        cfg = load_train_config(config_path, overrides)
    elif resume:
        probe = train_config_from_data({}, [o for o in overrides if o.startswith("out=")])
        saved = Path(probe.out) / "config.yaml"
        if not saved.is_file():
            raise ConfigError(f"nothing to resume: {saved} does not exist (set out=RUN_FOLDER)")
        cfg = load_yaml(TrainConfig, saved, overrides)
    else:
        cfg = train_config_from_data({}, overrides)
    return train(cfg, resume=resume)
