"""The training run's logs: ``metrics.csv`` (and TensorBoard when installed)."""

from __future__ import annotations

import csv
import io
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mtgnav._io import atomic_write_text, named_write

log = logging.getLogger(__name__)


class MetricsLog:
    """metrics.csv (and TensorBoard when installed); a no-op on ranks other than 0."""

    def __init__(self, out: Path, enabled: bool, tensorboard: bool, resume_step: int | None):
        self.path = out / "metrics.csv"
        self.enabled = enabled
        self.columns: list[str] | None = None
        self.tb = None
        if not enabled:
            return
        if resume_step is not None and self.path.exists():
            self._truncate(resume_step)
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                log.info("TensorBoard is not installed; logging to %s only", self.path)
            else:
                self.tb = SummaryWriter(str(out / "tensorboard"), purge_step=resume_step)

    def _truncate(self, step: int) -> None:
        """Drop rows logged after the checkpoint being resumed (they will be logged again)."""
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            self.columns = list(reader.fieldnames or []) or None
            rows = []
            for row in reader:
                try:
                    if int(row["step"]) <= step:
                        rows.append(row)
                except (KeyError, TypeError, ValueError):
                    continue
        if self.columns is None:
            return
        buf = io.StringIO()
        writer = csv.DictWriter(buf, self.columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.path, buf.getvalue())

    def write(self, row: dict[str, Any], loss_keys: Iterable[str]) -> None:
        if not self.enabled:
            return
        if self.columns is None:
            keys = sorted(loss_keys)
            self.columns = (
                ["step", "epoch", "minutes"]
                + [f"train/{k}" for k in keys]
                + [f"val/{k}" for k in keys]
                + ["val/coverage", "val/nontraversable"]
                + (["val/head_iou"] if "head" in keys else [])  # a model with a head
            )
            with named_write(self.path), open(self.path, "w", newline="") as f:
                csv.DictWriter(f, self.columns, lineterminator="\n").writeheader()
        with named_write(self.path), open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, self.columns, extrasaction="ignore", lineterminator="\n")
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})
        if self.tb is not None:
            for key, value in row.items():
                if "/" in key:
                    self.tb.add_scalar(key, value, row["step"])

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
