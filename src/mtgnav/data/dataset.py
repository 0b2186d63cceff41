"""Reading datasets: a PyTorch ``Dataset`` over one split, and a collate function.

Each item is a dict of NumPy arrays:

- ``ranges`` (S, R, W) float32 [m] and ``intensity`` (S, R, W) float32 in [0, 1], oldest first
  (S = ``sensor.n_scans``, 3 by default);
- ``velocities`` (V, 2) float32 (v [m/s], w [rad/s]), oldest first (V = ``sensor.n_velocities``);
- ``gt_paths`` (G, T, 2) float32, robot frame, origin excluded (T = ``task.n_waypoints``);
- ``dist_field`` (H, W) float32 *signed* distance [m] to the nearest non-traversable cell on the
  local grid (negative inside non-traversable ground), derived on load from the world map;
- ``pose`` (3,) float64 true pose, ``occlusion`` float, ``index`` int;
- ``mount_height`` float: the lidar height [m] the sample was recorded at (datasets built with
  ``mount_height_range`` draw one per world; older shards: the manifest's nominal height).

``collate`` pads the variable number of ground-truth paths and adds ``gt_mask`` (B, G).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from mtgnav.config import ConfigError, from_dict
from mtgnav.data.format import (
    DatasetError,
    Shard,
    manifest_id,
    read_manifest,
    read_shard,
    shard_path,
    verify_shard,
)
from mtgnav.generators.frame import EvalFrame
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import local_grid_points, sample_field
from mtgnav.world.localgrid import LocalGridConfig

SPLITS = ("train", "val", "test", "all")


def _legacy_specs(settings: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Task and sensor of a manifest written before the specs existed (their values were then
    spread over the lidar, robot and ground-truth settings and the history lengths)."""
    lidar, robot, gt = settings["lidar"], settings["robot"], settings["groundtruth"]
    task = {
        "n_waypoints": gt["n_waypoints"],
        "horizon": gt["distance"],
        "fov_deg": gt["fov_deg"],
        "profile": gt["profile"],
        "robot_radius": gt["robot_radius"],
    }
    beams = ("n_rings", "elevation_min_deg", "elevation_max_deg", "azimuth_resolution_deg")
    ranges = ("hfov_deg", "mount_height", "min_range", "max_range")
    sensor = {k: lidar[k] for k in beams + ranges} | {
        "scan_period": 1.0 / robot["lidar_rate"],
        "velocity_period": 1.0 / robot["odom_rate"],
        "n_scans": settings["n_scans"],
        "n_velocities": settings["n_velocities"],
    }
    return task, sensor


def manifest_specs(man: dict[str, Any], where: str | Path) -> tuple[TaskSpec, SensorSpec]:
    """The ``TaskSpec`` and ``SensorSpec`` a dataset was built with, read from its manifest
    (older manifests without them: derived from their settings). DatasetError names the file."""
    try:
        if "task" in man and "sensor" in man:
            task, sensor = man["task"], man["sensor"]
        else:
            task, sensor = _legacy_specs(man["settings"])
        return (
            TaskSpec.from_dict(task, where=f"{where} task"),
            SensorSpec.from_dict(sensor, where=f"{where} sensor"),
        )
    except (KeyError, TypeError, ZeroDivisionError, ConfigError) as e:
        raise DatasetError(
            f"{where}: no readable task and sensor specs ({e}); the manifest is damaged"
        ) from e


class MTGDataset(Dataset):
    """Samples of one split (``train``, ``val``, ``test`` or ``all``) of a dataset folder.

    ``task`` and ``sensor`` are the specs the dataset was built with (``manifest_specs``);
    ``lidar_geometry`` is the sensor's. Shards are checked against the manifest's checksums
    when opened; ``verify=False`` skips that (for quick looks at huge datasets). The signed
    distance fields that ``__getitem__`` samples (about 1 s per world) are derived up front, or,
    with ``fields=False`` (for readers of frames only: figures, evaluation), when first needed.
    """

    def __init__(
        self, root: str | Path, split: str = "train", verify: bool = True, fields: bool = True
    ):
        self.root = Path(root)
        if split not in SPLITS:
            raise DatasetError(f"unknown split {split!r}; choose one of {SPLITS}")
        self.manifest = read_manifest(self.root)
        self.manifest_id = manifest_id(self.manifest)
        settings = self.manifest["settings"]
        self.task, self.sensor = manifest_specs(self.manifest, self.root / "manifest.json")
        self.lidar_geometry = self.sensor.geometry()
        self.grid = from_dict(
            LocalGridConfig, settings["grid"], where=f"{self.root / 'manifest.json'} settings.grid"
        )
        self.profile = self.task.profile
        names = (
            [w["name"] for w in self.manifest["worlds"]]
            if split == "all"
            else self.manifest["splits"][split]
        )
        by_name = {w["name"]: w for w in self.manifest["worlds"]}
        self.shards: list[Shard] = []
        for name in names:
            entry = by_name[name]
            path = verify_shard(self.root, entry) if verify else shard_path(self.root, entry)
            self.shards.append(read_shard(path))
        self._sdf: list[np.ndarray | None] = [
            s.world.signed_distance_field(self.profile) if fields else None for s in self.shards
        ]
        counts = [len(s.sample_pose) for s in self.shards]
        self._starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(shard number, sample number in that shard) of a dataset index."""
        if not 0 <= index < len(self):
            raise IndexError(f"sample {index} out of range for {len(self)} samples")
        w = int(np.searchsorted(self._starts, index, side="right") - 1)
        return w, int(index - self._starts[w])

    def observation(self, index: int) -> Observation:
        """The raw observation (sensor.n_scans scans, sensor.n_velocities velocities) of a
        sample, as a robot would give it."""
        w, i = self.locate(index)
        s = self.shards[w]
        scans = s.sample_scans[i]
        return Observation(
            ranges=s.ranges(scans),
            intensity=s.scan_intensity[scans],
            velocities=s.odom[s.sample_odom[i]],
            geometry=self.lidar_geometry,
        )

    def __getitem__(self, index: int) -> dict[str, Any]:
        w, i = self.locate(index)
        s = self.shards[w]
        obs = self.observation(index)
        pose = s.sample_pose[i]
        pts = local_grid_points(pose, self.grid.frame)
        if self._sdf[w] is None:
            self._sdf[w] = s.world.signed_distance_field(self.profile)
        sdf = sample_field(s.world, self._sdf[w], pts, outside=-1.0).astype(np.float32)
        return {
            "ranges": obs.ranges,
            "intensity": obs.intensity.astype(np.float32) / 255.0,
            "velocities": obs.velocities.astype(np.float32),
            "gt_paths": s.gt(i),
            "dist_field": sdf,
            "pose": pose,
            "occlusion": float(s.sample_occlusion[i]),
            "index": index,
            "mount_height": self.mount_height(index),
        }

    def mount_height(self, index: int) -> float:
        """Lidar height [m] sample ``index`` was recorded at (nominal for older shards)."""
        w, i = self.locate(index)
        heights = self.shards[w].sample_mount_height
        return float(self.sensor.mount_height if heights is None else heights[i])

    def world_of(self, index: int):
        """The semantic map of the world a sample comes from."""
        return self.shards[self.locate(index)[0]].world

    def sample_name(self, index: int) -> str:
        w, i = self.locate(index)
        return f"{self.shards[w].name}/{i:05d}"

    def iter_frames(self, indices: list[int] | None = None) -> Iterator[Any]:
        """``EvalFrame`` objects for the evaluation harness (all samples by default)."""
        for k in range(len(self)) if indices is None else indices:
            w, i = self.locate(k)
            yield EvalFrame(
                observation=self.observation(k),
                pose=self.shards[w].sample_pose[i],
                gt_paths=self.shards[w].gt(i),
                world=self.shards[w].world,
                profile=self.profile,
                frame_id=self.sample_name(k),
                occlusion=float(self.shards[w].sample_occlusion[i]),
            )


def collate(items: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack items into a batch, padding ground-truth paths to the largest G with ``gt_mask``."""
    g = max(len(it["gt_paths"]) for it in items)
    t = items[0]["gt_paths"].shape[1]
    gt = np.zeros((len(items), g, t, 2), np.float32)
    mask = np.zeros((len(items), g), bool)
    for b, it in enumerate(items):
        n = len(it["gt_paths"])
        gt[b, :n] = it["gt_paths"]
        mask[b, :n] = True
    batch = {
        key: torch.from_numpy(np.stack([it[key] for it in items]))
        for key in ("ranges", "intensity", "velocities", "dist_field", "pose")
    }
    batch["gt_paths"] = torch.from_numpy(gt)
    batch["gt_mask"] = torch.from_numpy(mask)
    batch["occlusion"] = torch.tensor([it["occlusion"] for it in items])
    batch["index"] = torch.tensor([it["index"] for it in items])
    if all("mount_height" in it for it in items):
        batch["mount_height"] = torch.tensor([it["mount_height"] for it in items])
    return batch
