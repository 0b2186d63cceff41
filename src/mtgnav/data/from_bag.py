"""A dataset from a robot's own recording: a bag (clouds, odometry, map-frame poses) + its map.

What ``mtgnav data from-bag`` does, so a user trains on their own robot's data the way the
paper did on its campus:

1. Check the three topics (cloud, odometry, pose) exist with accepted types (``BagError``
   names a missing topic or a wrong type), and read the odometry and pose streams.
2. Pick samples: every ``sample_stride * sensor.scan_period`` seconds (the synthetic builder's
   spacing), a cloud whose history is complete: ``n_scans - 1`` older clouds within
   ``scan_tolerance`` (default half a scan period) of ``scan_period`` steps back, odometry
   covering the ``n_velocities`` readings ``velocity_period`` apart up to the cloud's stamp
   (interpolated linearly between readings, no gap longer than ``max_odom_gap``), and poses on
   both sides of the cloud's stamp within ``max_pose_gap`` (interpolated; yaw on the shorter
   arc). Scans and velocities are picked exactly as ``planning.ScanHistory`` picks them on the
   robot, so training and running see the same history.
3. Ground truth from the traversability map at each sample's pose (the same planner as
   synthetic data); frames without a reachable target are left out and counted.
4. Split by **time blocks**, never by frame: the timeline is cut into blocks of
   ``block_seconds``; samples within ``gap_seconds / 2`` of a boundary between blocks are
   dropped, so that no two blocks share near-identical frames or history; each block is one
   shard ("world") and blocks are assigned to train / val / test like worlds are.
5. Clouds become range images with ``sensors.pointcloud.cloud_to_scan`` and the dataset's
   ``SensorSpec``. The lidar is taken to sit above the origin of the robot's base frame (the
   pose's child frame), axes aligned, at the spec's mount height; clouds must be in that
   lidar frame (x forward, y left, z up).

The output is an ordinary dataset folder (``data.format``): manifest + one HDF5 shard per block,
readable by ``MTGDataset``, ``mtgnav train`` and ``mtgnav eval``. ``sample_people`` is -1
(unknown: a bag does not say where people are).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mtgnav._io import atomic_write_json, writable_dir
from mtgnav.bags import CLOUD_TYPES, POSE_TYPES, BagError, BagReader, Series
from mtgnav.bags.io import TF_TYPE, interpolate_poses
from mtgnav.bags.messages import stamp_ns_of
from mtgnav.bags.topics import Topics
from mtgnav.config import ConfigError, to_dict
from mtgnav.data.builder import make_manifest
from mtgnav.data.config import DatasetConfig, fit_to_map
from mtgnav.data.format import (
    DatasetError,
    WorldRecord,
    settings_hash,
    split_worlds,
    write_shard,
)
from mtgnav.data.simulation import occlusion_share
from mtgnav.groundtruth import GroundTruthPlanner
from mtgnav.sensors.pointcloud import CloudConfig, PointCloudError, cloud_to_scan
from mtgnav.world.grid import SemanticMap

log = logging.getLogger(__name__)


# Where the velocities come from: the bag's odometry topic, or the clouds (lidar odometry).
ODOM_SOURCES = ("topic", "lidar")
LIDAR_ODOMETRY_NOTE = (
    "odometry estimated from the clouds by scan-to-scan registration (lidar odometry), not measured"
)


@dataclass
class FromBagConfig(Topics):
    """How a bag becomes samples (times [s]): its ``Topics`` (odom_topic None with odom_source
    "lidar"; a pose_topic is required) and the rules below; the rest (specs, ground truth, grid,
    sample spacing, split fractions, seed) is the ``DatasetConfig``'s."""

    odom_source: str = "topic"  # "topic": odom_topic's twists; "lidar": estimated from the
    # clouds (sensors.odometry), flagged in the manifest
    block_seconds: float = 60.0
    gap_seconds: float = 10.0
    scan_tolerance: float | None = None  # history clouds this close to their slot; None: half
    # the scan period, as planning.HistoryConfig
    max_pose_gap: float = 0.5  # bracketing poses at most this far apart
    max_odom_gap: float = 0.5  # an odometry reading is at most this old
    max_bad_share: float = 0.5  # more clouds that do not fit the sensor spec (or more
    # odometry readings that are not finite): an error
    max_off_map_share: float = 0.5  # more sampled poses off the map or off traversable
    # ground: an error (the map of another place, or poses in another frame)
    cloud: CloudConfig = field(default_factory=CloudConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.odom_source not in ODOM_SOURCES:
            raise ConfigError(
                f"FromBagConfig.odom_source {self.odom_source!r} is not one of {ODOM_SOURCES}"
            )
        for name in ("cloud_topic", "odom_topic", "pose_topic"):
            if name == "odom_topic" and self.odom_source == "lidar":
                continue
            if not getattr(self, name):
                raise ConfigError(
                    f"FromBagConfig.{name} must name a topic"
                    + (
                        " (or use odom_source 'lidar': --odom-source lidar)"
                        * (name == "odom_topic")
                    )
                )
        for name in ("block_seconds", "scan_tolerance", "max_pose_gap", "max_odom_gap"):
            v = getattr(self, name)
            if v is None and name == "scan_tolerance":
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"FromBagConfig.{name} must be > 0, got {v!r}")
        if not (0 <= self.gap_seconds < self.block_seconds):
            raise ConfigError(
                f"FromBagConfig.gap_seconds must lie in [0, block_seconds = "
                f"{self.block_seconds}), got {self.gap_seconds}"
            )
        for name in ("max_bad_share", "max_off_map_share"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                raise ConfigError(f"FromBagConfig.{name} must lie in [0, 1], got {v!r}")


def velocity_history(
    odom: Series, t_ns: int, n: int, period_ns: int, max_gap_ns: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """(times (n,) int64 [ns], (v, w) (n, 2)) at ``t - (n-1) * period ... t``, oldest first,
    interpolated linearly between readings; None when the readings do not cover that span or
    leave a gap longer than ``max_gap_ns`` in it (or after its last reading)."""
    times = t_ns - period_ns * np.arange(n - 1, -1, -1, dtype=np.int64)
    st = odom.stamp_ns
    if len(st) == 0 or st[0] > times[0] or st[-1] < t_ns - max_gap_ns:
        return None
    lo = max(int(np.searchsorted(st, times[0], side="right")) - 1, 0)
    hi = int(np.searchsorted(st, t_ns, side="left"))
    span = np.append(st[lo : hi + 1], t_ns) if hi >= len(st) else st[lo : hi + 1]
    if len(span) > 1 and np.diff(span).max() > max_gap_ns:
        return None
    rel = (times - st[0]).astype(np.float64)
    at = (st - st[0]).astype(np.float64)
    vw = np.stack([np.interp(rel, at, odom.values[:, c]) for c in range(2)], axis=-1)
    return times, vw


@dataclass
class _Sample:
    stamp_ns: int
    scans: list[int]  # cloud indices, oldest first
    odom_ns: np.ndarray  # (n_velocities,) stamps of the velocities
    odom: np.ndarray  # (n_velocities, 2) (v, w)
    pose: np.ndarray  # (3,)
    paths: np.ndarray  # (G, T, 2)


def _check_topics(bag: BagReader, cfg: FromBagConfig) -> None:
    bag.require(cfg.cloud_topic, CLOUD_TYPES, "--cloud-topic")
    if cfg.odom_source == "topic":
        bag.require_odometry(cfg.odom_topic)
    bag.require(cfg.pose_topic, (*POSE_TYPES, TF_TYPE), "--pose-topic")


def _cloud_stamps(bag: BagReader, topic: str) -> tuple[np.ndarray, set[str]]:
    stamps, frames = [], set()
    for _, msg, _ in bag.messages(topic):
        stamps.append(stamp_ns_of(msg.header.stamp))
        frames.add(str(msg.header.frame_id))
    st = np.array(stamps, np.int64)
    if np.any(np.diff(st) <= 0):
        raise BagError(
            f"{bag.path}: --cloud-topic {topic!r} has stamps that do not increase in bag order "
            "(replayed or reordered clouds)"
        )
    return st, frames


def _pick_samples(
    cloud_ns: np.ndarray,
    odom: Series,
    poses: Series,
    dataset: DatasetConfig,
    cfg: FromBagConfig,
) -> tuple[list[tuple[int, list[int], np.ndarray, np.ndarray]], dict[str, int]]:
    """(newest cloud index, history cloud indices, odometry indices, pose) per candidate."""
    sensor = dataset.sensor
    scan_ns = round(sensor.scan_period * 1e9)
    tol = 0.5 * sensor.scan_period if cfg.scan_tolerance is None else cfg.scan_tolerance
    tol_ns = round(tol * 1e9)
    spacing_ns = round(dataset.sample_stride * sensor.scan_period * 1e9)
    pose_at, pose_ok = interpolate_poses(poses, cloud_ns, round(cfg.max_pose_gap * 1e9))
    counts = {"no_history": 0, "no_odometry": 0, "no_pose": 0}
    picked = []
    last = None
    for i, t in enumerate(cloud_ns):
        if last is not None and t < last + spacing_ns - tol_ns:
            continue
        hist = []
        for j in range(sensor.n_scans - 1, 0, -1):
            want = t - j * scan_ns
            k = _nearest(cloud_ns[:i], want)
            if k < 0 or abs(int(cloud_ns[k]) - want) > tol_ns or (hist and hist[-1] == k):
                hist = None
                break
            hist.append(k)
        if hist is None:
            counts["no_history"] += 1
            continue
        od = velocity_history(
            odom,
            int(t),
            sensor.n_velocities,
            round(sensor.velocity_period * 1e9),
            round(cfg.max_odom_gap * 1e9),
        )
        if od is None:
            counts["no_odometry"] += 1
            continue
        if not pose_ok[i]:
            counts["no_pose"] += 1
            continue
        picked.append((i, [*hist, i], od, pose_at[i]))
        last = int(t)
    return picked, counts


def _finite_odometry(odom: Series, bag_path: Path, cfg: FromBagConfig) -> Series:
    """``odom`` without its non-finite readings (NaN or inf twists: samples needing them are
    left out as without odometry); BagError when more than ``max_bad_share`` of them are."""
    ok = np.isfinite(odom.values).all(axis=1)
    n_bad = int((~ok).sum())
    if n_bad == 0:
        return odom
    if n_bad > cfg.max_bad_share * len(ok):
        raise BagError(
            f"{bag_path}: {n_bad} of {len(ok)} readings on --odom-topic {odom.topic!r} "
            f"({n_bad / len(ok):.0%}) are not finite (NaN or inf twists); fix the recording "
            "or choose another odometry topic"
        )
    log.warning("%s: %d non-finite odometry readings left out", bag_path, n_bad)
    return Series(odom.stamp_ns[ok], odom.values[ok], odom.frame_id, odom.topic)


def _check_poses_fit(
    poses: np.ndarray,
    world: SemanticMap,
    profile: str,
    cfg: FromBagConfig,
    bag_path: Path,
    map_path: Path,
) -> None:
    """Refuse a map that the sampled poses (N, 3) do not fit: more than ``max_off_map_share``
    of them off the map or on ground ``profile`` cannot cross (another campus's map, or poses
    in another frame) would leave a dataset of a few stray frames."""
    if len(poses) == 0:
        return
    rc = world.frame.world_to_cell(poses[:, :2])
    inside = world.frame.contains(rc)
    trav = np.zeros(len(poses), bool)
    trav[inside] = world.traversable(profile)[rc[inside, 0], rc[inside, 1]]
    off, blocked = int((~inside).sum()), int((inside & ~trav).sum())
    if off + blocked > cfg.max_off_map_share * len(poses):
        raise DatasetError(
            f"{bag_path}: the poses do not fit the map {map_path}: of {len(poses)} sampled "
            f"poses {off / len(poses):.0%} fall off the map and {blocked / len(poses):.0%} on "
            f"ground a {profile} robot cannot cross; is it the map of this place, and are "
            "--pose-topic's poses in its frame?"
        )


def _nearest(sorted_ns: np.ndarray, t: int) -> int:
    """Index of the stamp nearest ``t`` in an ascending array (the earlier on a tie); -1 if
    empty."""
    if len(sorted_ns) == 0:
        return -1
    j = int(np.searchsorted(sorted_ns, t))
    if j == len(sorted_ns):
        return j - 1
    if j > 0 and t - sorted_ns[j - 1] <= sorted_ns[j] - t:
        return j - 1
    return j


def _blocks(stamps_ns: np.ndarray, cfg: FromBagConfig) -> tuple[np.ndarray, np.ndarray]:
    """Block index (N,) of each sample and a mask (N,) of those kept (away from the gaps)."""
    if len(stamps_ns) == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    rel = (stamps_ns - stamps_ns[0]) * 1e-9
    block = np.floor(rel / cfg.block_seconds).astype(np.int64)
    # distance to the nearest internal boundary (k * B, k >= 1, k <= last block)
    k = np.clip(np.rint(rel / cfg.block_seconds), 1, max(int(block.max()), 1))
    near = np.abs(rel - k * cfg.block_seconds) < cfg.gap_seconds / 2
    keep = ~near if block.max() > 0 else np.ones(len(rel), bool)
    return block, keep


def dataset_from_bag(
    bag_path: str | Path,
    map_path: str | Path,
    out: str | Path,
    dataset: DatasetConfig | None = None,
    cfg: FromBagConfig | None = None,
    map_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Build a dataset folder ``out`` from a bag and the traversability map of where it was
    recorded; returns the manifest. See the module docstring for the rules."""
    from mtgnav.world.io import load_map

    bag_path, map_path, out = Path(bag_path), Path(map_path), Path(out)
    src, dst = bag_path.resolve(), out.resolve()
    if src == dst or src.is_relative_to(dst) or dst.is_relative_to(src):
        raise DatasetError(
            f"--out {out}: is (or holds, or lies inside) the input bag {bag_path}; "
            "write the dataset to another folder"
        )
    dataset = dataset or DatasetConfig()
    cfg = cfg or FromBagConfig()
    if cfg.gap_seconds < (dataset.sensor.n_scans - 1) * dataset.sensor.scan_period:
        raise ConfigError(
            f"FromBagConfig.gap_seconds {cfg.gap_seconds} s is shorter than a sample's scan "
            f"history ({(dataset.sensor.n_scans - 1) * dataset.sensor.scan_period:.2f} s): "
            "neighbouring blocks would share clouds"
        )
    if (out / "manifest.json").exists():
        raise DatasetError(f"{out}: already holds a dataset; choose another --out")
    world = load_map(map_path, **(map_kwargs or {}))
    task, sensor = dataset.task, dataset.sensor
    world.require_traversable(task.profile)
    dataset = fit_to_map(dataset, world.resolution)

    with BagReader(bag_path) as bag:
        _check_topics(bag, cfg)
        if cfg.odom_source == "lidar":
            odom = bag.lidar_odometry(cfg.cloud_topic, sensor.mount_height, "--cloud-topic")
        else:
            odom = bag.odometry(cfg.odom_topic, "--odom-topic")
        odom = _finite_odometry(odom, bag_path, cfg)
        poses = bag.poses(
            cfg.pose_topic, "--pose-topic", parent_frame=cfg.map_frame, child_frame=cfg.base_frame
        )
        cloud_ns, cloud_frames = _cloud_stamps(bag, cfg.cloud_topic)
        candidates, counts = _pick_samples(cloud_ns, odom, poses, dataset, cfg)
        _check_poses_fit(np.array([c[3] for c in candidates]), world, task.profile, cfg,
                         bag_path, map_path)  # fmt: skip

        planner = GroundTruthPlanner(world, task, dataset.groundtruth)
        samples: list[_Sample] = []
        unreachable = 0
        for i, hist, od, pose in candidates:
            gt = planner.plan(pose)
            if len(gt.paths) == 0:
                unreachable += 1
                continue
            paths = gt.paths.astype(np.float32)
            samples.append(_Sample(int(cloud_ns[i]), hist, od[0], od[1], pose, paths))
        block, keep = _blocks(np.array([s.stamp_ns for s in samples], np.int64), cfg)
        counts["in_gaps"] = int((~keep).sum())
        samples = [s for s, k in zip(samples, keep, strict=True) if k]
        block = block[keep]

        needed = sorted({k for s in samples for k in s.scans})
        scans, bad, first_error = {}, [], None
        want = set(needed)
        for k, (_, msg, _) in enumerate(bag.messages(cfg.cloud_topic)):
            if k not in want:
                continue
            cloud = bag.cloud_of(msg, cfg.cloud_topic)
            try:
                scans[k] = cloud_to_scan(cloud.points, sensor, cloud.stamp, cfg.cloud).scan
            except PointCloudError as e:
                bad.append(k)
                first_error = first_error or f"cloud at {cloud.stamp:.3f} s: {e}"
    if needed and len(bad) > cfg.max_bad_share * len(needed):
        raise BagError(
            f"{bag_path}: {len(bad)} of {len(needed)} clouds on {cfg.cloud_topic!r} do not fit "
            f"the dataset's sensor spec; first: {first_error}"
        )
    if bad:
        log.warning("%s: %d clouds left out (%s)", bag_path, len(bad), first_error)
        ok = [all(k in scans for k in s.scans) for s in samples]
        counts["bad_clouds"] = len(bad)
        samples = [s for s, o in zip(samples, ok, strict=True) if o]
        block = block[np.array(ok, bool)]
    if not samples:
        raise DatasetError(
            f"{bag_path}: no usable samples ({counts}, {unreachable} without a reachable "
            "target); check the topics' rates and stamps and that the poses lie on the map"
        )

    settings = to_dict(dataset) | {
        "source": {
            "kind": "bag",
            "bag": str(bag_path.resolve()),
            "map": str(map_path.resolve()),
            "cloud_frames": sorted(cloud_frames),
            "from_bag": to_dict(cfg),
        }
    }
    sid = settings_hash(settings)
    writable_dir(out / "worlds", what="--out")
    stem = (bag_path.stem if bag_path.is_file() else bag_path.name) or "bag"
    entries = []
    pose_at, _ = interpolate_poses(poses, cloud_ns, round(cfg.max_pose_gap * 1e9))
    for b in np.unique(block):
        members = [s for s, bb in zip(samples, block, strict=True) if bb == b]
        rec = _record(
            f"{stem}-block{int(b):03d}", members, scans, cloud_ns, pose_at, odom, world, dataset
        )
        rec.stats = {"unreachable_frames": 0, "raw_paths": 0}
        entry = write_shard(rec, out / "worlds" / f"{rec.name}.h5", sid)
        entry["source"] = str(bag_path)
        entry["time_range"] = [members[0].stamp_ns * 1e-9, members[-1].stamp_ns * 1e-9]
        entries.append(entry)
    if entries:
        entries[0]["stats"]["unreachable_frames"] = unreachable
    splits = split_worlds([e["name"] for e in entries], dataset.split, dataset.seed)
    missing = [k for k in ("train", "val", "test") if not splits[k]]
    if missing:
        log.warning(
            "%s: %d time block(s) give no %s split; record longer or pass a shorter block_seconds",
            out,
            len(entries),
            " and no ".join(missing),
        )
    man = make_manifest(dataset, settings, sid, entries, splits)
    man["from_bag"] = {
        "skipped": counts,
        "unreachable_frames": unreachable,
        "odometry": LIDAR_ODOMETRY_NOTE if cfg.odom_source == "lidar" else "measured",
    }
    if cfg.odom_source == "lidar":
        man["warnings"] = [f"odometry_estimated: {LIDAR_ODOMETRY_NOTE}"]
    atomic_write_json(out / "manifest.json", man)
    return man


def _record(
    name: str,
    samples: list[_Sample],
    scans: dict[int, Any],
    cloud_ns: np.ndarray,
    cloud_pose: np.ndarray,
    odom: Series,
    world: SemanticMap,
    dataset: DatasetConfig,
) -> WorldRecord:
    """One block's samples as a shard record: each scan stored once, each sample's velocity
    history (resampled to the sensor's velocity period) as its own readings."""
    used = sorted({k for s in samples for k in s.scans})
    scan_of = {k: j for j, k in enumerate(used)}
    geometry = dataset.sensor.geometry()
    n_vel = dataset.sensor.n_velocities
    ranges = np.stack([scans[k].ranges for k in used]).astype(np.float32)
    counts = [len(s.paths) for s in samples]
    pose = np.array([s.pose for s in samples], np.float64)
    margin = dataset.groundtruth.crop_size / 2
    xmin, ymin = pose[:, :2].min(axis=0) - margin
    xmax, ymax = pose[:, :2].max(axis=0) + margin
    return WorldRecord(
        name=name,
        seed=0,
        world=world.crop(xmin, ymin, xmax, ymax),
        scan_ranges=ranges,
        scan_intensity=np.stack([scans[k].intensity for k in used]).astype(np.uint8),
        scan_stamp=cloud_ns[used].astype(np.float64) * 1e-9,
        scan_pose=cloud_pose[used].astype(np.float64),
        odom_stamp=np.concatenate([s.odom_ns for s in samples]).astype(np.float64) * 1e-9,
        odom=np.concatenate([s.odom for s in samples]).astype(np.float32),
        sample_scans=np.array([[scan_of[k] for k in s.scans] for s in samples], np.int64),
        sample_odom=np.arange(len(samples) * n_vel, dtype=np.int64).reshape(-1, n_vel),
        sample_pose=pose,
        gt_offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        gt_paths=np.concatenate([s.paths for s in samples]).astype(np.float32),
        sample_occlusion=np.array(
            [occlusion_share(ranges[scan_of[s.scans[-1]]], geometry, s.paths) for s in samples],
            np.float32,
        ),
        sample_people=np.full(len(samples), -1, np.int32),
    )
