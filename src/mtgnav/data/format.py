"""The on-disk dataset format: a versioned JSON manifest and one HDF5 shard per world.

Layout of a dataset folder::

    manifest.json            format, version, settings, worlds, splits, counts, checksums
    worlds/<world>.h5        one shard per world (or per area of a user's map)
    worlds/<world>.json      sidecar written after its shard: checksum + settings hash

A shard holds the world's semantic map once, every lidar scan once (range images quantised to
2 mm, intensity as uint8), the odometry stream, and samples that refer to scans and odometry
readings by index. No pickle anywhere; every file is written atomically, and a shard only
counts once its sidecar (written after the shard) agrees with its checksum.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from mtgnav import safe_load
from mtgnav._io import atomic_path, atomic_write_json, sha256_file
from mtgnav.errors import MtgnavError
from mtgnav.world.grid import SemanticMap

FORMAT = "mtgnav-dataset"
VERSION = 1
RANGE_UNIT = 0.002  # [m] per count of the stored uint16 range images (100 m -> 50,000)


class DatasetError(MtgnavError, ValueError):
    """A dataset folder is missing, altered or of another format; the message names the file."""


@dataclass
class WorldRecord:
    """Everything one world contributes: filled by the builder, written by ``write_shard``.

    Shapes: scan_ranges (S, R, W) float32 [m]; scan_intensity (S, R, W) uint8; scan_stamp (S,);
    scan_pose (S, 3); odom_stamp (M,); odom (M, 2) (v [m/s], w [rad/s]); sample_scans (N, 3)
    and sample_odom (N, 10) indices, oldest first; sample_pose (N, 3); gt_offsets (N + 1,) into
    gt_paths (P, 16, 2) robot frame; sample_occlusion (N,) share of ground-truth waypoints the
    newest scan cannot see; sample_people (N,) pedestrians within 15 m in the field of view;
    sample_mount_height (N,) lidar height [m] the sample was recorded at (None: not recorded,
    the manifest's nominal ``sensor.mount_height``; older shards lack it).
    """

    name: str
    seed: int
    world: SemanticMap
    scan_ranges: np.ndarray
    scan_intensity: np.ndarray
    scan_stamp: np.ndarray
    scan_pose: np.ndarray
    odom_stamp: np.ndarray
    odom: np.ndarray
    sample_scans: np.ndarray
    sample_odom: np.ndarray
    sample_pose: np.ndarray
    gt_offsets: np.ndarray
    gt_paths: np.ndarray
    sample_occlusion: np.ndarray
    sample_people: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    sample_mount_height: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return len(self.sample_pose)


def settings_hash(settings: dict[str, Any]) -> str:
    """Short stable hash of the generator settings (the config dict)."""
    blob = json.dumps(settings, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _gz(**kw: Any) -> dict[str, Any]:
    # track_times=False: the same content gives the same bytes (and checksum) on every build
    return {
        "compression": "gzip",
        "compression_opts": 4,
        "shuffle": True,
        "track_times": False,
        **kw,
    }


def write_shard(rec: WorldRecord, path: Path, settings_id: str) -> dict[str, Any]:
    """Write ``rec`` to ``path`` atomically, then its sidecar; return the manifest entry."""
    q = np.clip(np.round(rec.scan_ranges / RANGE_UNIT), 0, np.iinfo(np.uint16).max)
    s, r, w = rec.scan_ranges.shape
    chunks = (1, r, w) if s else None  # a world without samples stores empty arrays
    # HDF5 builds the file in memory (core driver, no backing store) and Python writes its
    # bytes: a full disk is then one OSError naming the shard, not errors inside HDF5's C layer
    # at flush and close (dozens of tracebacks, then a segmentation fault).
    with h5py.File(f"{path.name}-in-memory", "w", driver="core", backing_store=False) as f:
        f.attrs.update(format=FORMAT, version=VERSION, world=rec.name, seed=rec.seed)
        g = f.create_group("map")
        g.create_dataset("classes", data=rec.world.classes, **_gz(chunks=True))
        g.attrs.update(resolution=rec.world.resolution, origin=np.array(rec.world.origin))
        g = f.create_group("scans")
        g.create_dataset("ranges", data=q.astype(np.uint16), **_gz(chunks=chunks))
        g.create_dataset("intensity", data=rec.scan_intensity, **_gz(chunks=chunks))
        g.create_dataset("stamp", data=rec.scan_stamp, track_times=False)
        g.create_dataset("pose", data=rec.scan_pose, track_times=False)
        g.attrs["range_unit"] = RANGE_UNIT
        g = f.create_group("odom")
        g.create_dataset("stamp", data=rec.odom_stamp, track_times=False)
        g.create_dataset("vw", data=rec.odom.astype(np.float32), track_times=False)
        g = f.create_group("samples")
        g.create_dataset("scans", data=rec.sample_scans.astype(np.int32), track_times=False)
        g.create_dataset("odom", data=rec.sample_odom.astype(np.int32), track_times=False)
        g.create_dataset("pose", data=rec.sample_pose, track_times=False)
        g.create_dataset("gt_offsets", data=rec.gt_offsets.astype(np.int64), track_times=False)
        g.create_dataset("gt_paths", data=rec.gt_paths.astype(np.float32), track_times=False)
        g.create_dataset(
            "occlusion", data=rec.sample_occlusion.astype(np.float32), track_times=False
        )
        g.create_dataset("people", data=rec.sample_people.astype(np.int32), track_times=False)
        if rec.sample_mount_height is not None:
            g.create_dataset(
                "mount_height",
                data=rec.sample_mount_height.astype(np.float32),
                track_times=False,
            )
        f.flush()
        image = f.id.get_file_image()
    with atomic_path(path) as tmp:
        tmp.write_bytes(image)
    entry = {
        "name": rec.name,
        "seed": rec.seed,
        "file": f"worlds/{path.name}",
        "sha256": sha256_file(path),
        "content_sha256": content_hash(rec, q.astype(np.uint16)),
        "bytes": path.stat().st_size,
        "n_samples": rec.n_samples,
        "n_scans": int(s),
        "n_gt_paths": int(len(rec.gt_paths)),
        "settings": settings_id,
        "stats": rec.stats,
    }
    atomic_write_json(path.with_suffix(".json"), entry)
    return entry


def content_hash(rec: WorldRecord, ranges_q: np.ndarray) -> str:
    """SHA-256 of what a shard stores (arrays as written, map, name, seed), independent of the
    HDF5 library's bytes: the same build on another machine gets the same hash."""
    h = hashlib.sha256()
    head = {
        "name": rec.name,
        "seed": int(rec.seed),
        "resolution": float(rec.world.resolution),
        "origin": [float(v) for v in rec.world.origin],
        "range_unit": RANGE_UNIT,
    }
    h.update(json.dumps(head, sort_keys=True).encode())
    arrays = {
        "map": rec.world.classes.astype(np.uint8),
        "ranges": ranges_q,
        "intensity": rec.scan_intensity.astype(np.uint8),
        "scan_stamp": rec.scan_stamp.astype(np.float64),
        "scan_pose": rec.scan_pose.astype(np.float64),
        "odom_stamp": rec.odom_stamp.astype(np.float64),
        "odom": rec.odom.astype(np.float32),
        "sample_scans": rec.sample_scans.astype(np.int32),
        "sample_odom": rec.sample_odom.astype(np.int32),
        "sample_pose": rec.sample_pose.astype(np.float64),
        "gt_offsets": rec.gt_offsets.astype(np.int64),
        "gt_paths": rec.gt_paths.astype(np.float32),
        "occlusion": rec.sample_occlusion.astype(np.float32),
        "people": rec.sample_people.astype(np.int32),
    }
    if rec.sample_mount_height is not None:  # absent: the hash of a shard without it, as before
        arrays["mount_height"] = rec.sample_mount_height.astype(np.float32)
    for key, a in arrays.items():
        a = np.ascontiguousarray(a)
        h.update(f"{key}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def finished_shard(path: Path, settings_id: str) -> dict[str, Any] | None:
    """The sidecar entry of a shard that was completely written with these settings, else None.

    Used on resume: a shard without a matching sidecar (killed mid-write, other settings,
    altered bytes) is rebuilt.
    """
    side = path.with_suffix(".json")
    if not (path.exists() and side.exists()):
        return None
    try:
        entry = safe_load.load_json(side, DatasetError)
    except DatasetError:
        return None
    if not isinstance(entry, dict):
        return None
    if entry.get("settings") != settings_id or entry.get("sha256") != sha256_file(path):
        return None
    return entry


@dataclass
class Shard:
    """A world's shard loaded into memory (arrays as in ``WorldRecord``).

    Range images stay quantised (uint16, ``range_unit`` metres per count) to keep a whole split
    in memory; ``ranges`` converts the scans that a sample needs.
    """

    name: str
    world: SemanticMap
    scan_ranges_q: np.ndarray
    range_unit: float
    scan_intensity: np.ndarray
    scan_pose: np.ndarray
    scan_stamp: np.ndarray
    odom: np.ndarray
    odom_stamp: np.ndarray
    sample_scans: np.ndarray
    sample_odom: np.ndarray
    sample_pose: np.ndarray
    gt_offsets: np.ndarray
    gt_paths: np.ndarray
    sample_occlusion: np.ndarray
    sample_people: np.ndarray
    sample_mount_height: np.ndarray | None = None  # (N,) [m]; None in shards without it

    def ranges(self, scans: np.ndarray) -> np.ndarray:
        """Range images (S, R, W) float32 [m] of the given scan indices."""
        return self.scan_ranges_q[scans].astype(np.float32) * np.float32(self.range_unit)

    def gt(self, i: int) -> np.ndarray:
        """Ground-truth paths (G, 16, 2) of sample ``i``."""
        return self.gt_paths[self.gt_offsets[i] : self.gt_offsets[i + 1]]


# A shard's arrays may hold at most this many times its file's bytes (plus MIN_EXPANSION):
# gzip packs a uniform map at most about 1,000:1, so more is a crafted file (an HDF5 array of
# 10^12 unwritten elements costs no disk) that would exhaust memory when read.
MAX_EXPANSION = 10_000
MIN_EXPANSION = 256 * 1024 * 1024  # [bytes]


def _check_sizes(f: h5py.File, path: Path) -> None:
    """DatasetError unless the arrays of open shard ``f`` fit MAX_EXPANSION (read nothing)."""
    sizes: list[int] = []

    def add(_: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            sizes.append(obj.size * obj.dtype.itemsize)

    f.visititems(add)
    limit = MAX_EXPANSION * path.stat().st_size + MIN_EXPANSION
    if sum(sizes) > limit:
        raise DatasetError(
            f"{path}: its arrays would take {sum(sizes):,} bytes, more than the {limit:,} "
            f"allowed ({MAX_EXPANSION} x its file size + {MIN_EXPANSION:,}); a crafted shard"
        )


def check_shard(shard: Shard, path: Path) -> None:
    """DatasetError naming ``path`` unless every array length and every index of ``shard``
    fits: per-sample arrays of N rows, scan and odometry indices within their arrays,
    ground-truth offsets from 0 to P, non-decreasing. Vectorised, once per shard on open, so
    that no sample fails (or reads another sample's data) at use."""

    def bad(what: str) -> DatasetError:
        return DatasetError(f"{path}: {what}; the shard is damaged (rebuild the dataset)")

    n_scans, n_odom = len(shard.scan_ranges_q), len(shard.odom)
    n = len(shard.sample_pose)
    lengths = {
        "scans/intensity": (shard.scan_intensity, n_scans),
        "scans/pose": (shard.scan_pose, n_scans),
        "scans/stamp": (shard.scan_stamp, n_scans),
        "odom/stamp": (shard.odom_stamp, n_odom),
        "samples/scans": (shard.sample_scans, n),
        "samples/odom": (shard.sample_odom, n),
        "samples/occlusion": (shard.sample_occlusion, n),
        "samples/people": (shard.sample_people, n),
        "samples/gt_offsets": (shard.gt_offsets, n + 1),
    }
    if shard.sample_mount_height is not None:
        lengths["samples/mount_height"] = (shard.sample_mount_height, n)
    for key, (a, want) in lengths.items():
        if len(a) != want:
            raise bad(f"{key} has {len(a)} rows, expected {want}")
    for key, a, size in (
        ("samples/scans", shard.sample_scans, n_scans),
        ("samples/odom", shard.sample_odom, n_odom),
        ("samples/gt_offsets", shard.gt_offsets, len(shard.gt_paths) + 1),
    ):
        if a.dtype.kind not in "iu" or a.ndim != (1 if key.endswith("offsets") else 2):
            raise bad(f"{key} must be an integer array, got {a.dtype} of shape {a.shape}")
        if a.size and (int(a.min()) < 0 or int(a.max()) >= size):
            i = int(np.argmax((a < 0) | (a >= size)))
            value = a.reshape(-1)[i]
            raise bad(f"{key} refers to index {value}, outside 0..{size - 1}")
    off = shard.gt_offsets
    if off[0] != 0 or off[-1] != len(shard.gt_paths) or np.any(np.diff(off) < 0):
        raise bad(
            f"samples/gt_offsets must rise from 0 to {len(shard.gt_paths)} (the ground-truth paths)"
        )


def read_shard(path: Path) -> Shard:
    """Load a shard, checking its format, its array sizes (before reading them) and every
    index it holds (``check_shard``); DatasetError names the file on any problem."""
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT or int(f.attrs.get("version", -1)) != VERSION:
                raise DatasetError(
                    f"{path}: not an {FORMAT} v{VERSION} shard "
                    f"(format={f.attrs.get('format')!r}, version={f.attrs.get('version')!r})"
                )
            _check_sizes(f, path)
            m = f["map"]
            world = SemanticMap(
                m["classes"][()],
                float(m.attrs["resolution"]),
                tuple(m.attrs["origin"]),
                str(f.attrs["world"]),
            )
            sc, od, sa = f["scans"], f["odom"], f["samples"]
            unit = float(sc.attrs["range_unit"])
            shard = Shard(
                name=str(f.attrs["world"]),
                world=world,
                scan_ranges_q=sc["ranges"][()],
                range_unit=unit,
                scan_intensity=sc["intensity"][()],
                scan_pose=sc["pose"][()],
                scan_stamp=sc["stamp"][()],
                odom=od["vw"][()],
                odom_stamp=od["stamp"][()],
                sample_scans=sa["scans"][()],
                sample_odom=sa["odom"][()],
                sample_pose=sa["pose"][()],
                gt_offsets=sa["gt_offsets"][()],
                gt_paths=sa["gt_paths"][()],
                sample_occlusion=sa["occlusion"][()],
                sample_people=sa["people"][()],
                sample_mount_height=sa["mount_height"][()] if "mount_height" in sa else None,
            )
    except DatasetError:
        raise
    except (OSError, KeyError, TypeError, ValueError) as e:
        raise DatasetError(f"{path}: unreadable or incomplete shard ({e})") from e
    check_shard(shard, path)
    return shard


def read_manifest(root: Path) -> dict[str, Any]:
    """Load and check ``root/manifest.json``; DatasetError on a missing or foreign manifest."""
    path = Path(root) / "manifest.json"
    if not path.exists():
        raise DatasetError(f"{path}: no manifest; is {root} an mtgnav dataset folder?")
    man = safe_load.load_json(path, DatasetError)
    if not isinstance(man, dict):
        raise DatasetError(f"{path}: expected a JSON object, got a JSON {type(man).__name__}")
    if man.get("format") != FORMAT:
        raise DatasetError(f"{path}: format {man.get('format')!r} is not {FORMAT!r}")
    if man.get("version") != VERSION:
        raise DatasetError(
            f"{path}: format version {man.get('version')!r} is not supported "
            f"(this mtgnav reads version {VERSION})"
        )
    check_manifest(man, path)
    return man


# Keys every world entry of a manifest has, and their types.
_ENTRY_KEYS = {
    "name": str,
    "file": str,
    "sha256": str,
    "n_samples": int,
    "n_scans": int,
    "n_gt_paths": int,
    "bytes": int,
    "stats": dict,
}
_COUNT_KEYS = ("worlds", "samples", "scans", "unreachable_frames", "bytes")


def check_manifest(man: dict[str, Any], path: Path | str = "manifest.json") -> None:
    """DatasetError naming ``path`` and the key unless ``man`` has every key readers use."""

    def bad(what: str) -> DatasetError:
        return DatasetError(f"{path}: {what}; the manifest is damaged (rebuild the dataset)")

    for key, tp in (("settings", dict), ("worlds", list), ("splits", dict), ("counts", dict)):
        if key not in man:
            raise bad(f"missing key {key!r}")
        if not isinstance(man[key], tp):
            raise bad(f"{key!r} must be a JSON {'object' if tp is dict else 'array'}")
    for k in ("lidar", "grid", "groundtruth"):
        if not isinstance(man["settings"].get(k), dict):
            raise bad(f"settings.{k} is missing")
    names = set()
    for i, entry in enumerate(man["worlds"]):
        if not isinstance(entry, dict):
            raise bad(f"worlds[{i}] must be a JSON object")
        for key, tp in _ENTRY_KEYS.items():
            value = entry.get(key)
            if not isinstance(value, tp) or isinstance(value, bool):
                raise bad(f"worlds[{i}].{key} is missing or not a {tp.__name__}")
        names.add(entry["name"])
    for split, members in man["splits"].items():
        if not isinstance(members, list) or not all(isinstance(n, str) for n in members):
            raise bad(f"splits.{split} must be a list of world names")
        unknown = sorted(set(members) - names)
        if unknown:
            raise bad(f"splits.{split} names worlds {unknown[:3]} that the manifest lacks")
    for split in ("train", "val", "test"):
        if split not in man["splits"]:
            raise bad(f"splits.{split} is missing")
    for key in _COUNT_KEYS:
        value = man["counts"].get(key)
        if not isinstance(value, int) or isinstance(value, bool):
            raise bad(f"counts.{key} is missing or not an integer")


def manifest_id(man: dict[str, Any]) -> str:
    """Identifier of a dataset: hash of its settings and of its shards' content (arrays, not
    HDF5 bytes, so a rebuild elsewhere gets the same id). Manifests written before shards had
    a ``content_sha256`` keep their id from the shards' file checksums."""
    worlds = man["worlds"]
    if worlds and all("content_sha256" in w for w in worlds):
        pairs = [(w["name"], w["content_sha256"]) for w in worlds]
        blob = json.dumps({"settings": man["settings"], "content": pairs}, sort_keys=True)
    else:
        pairs = [(w["name"], w["sha256"]) for w in worlds]
        blob = json.dumps({"settings": man["settings"], "worlds": pairs}, sort_keys=True)
    blob = blob.encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def shard_path(root: Path, entry: dict[str, Any]) -> Path:
    """Path of a manifest entry's shard, confined to ``root`` and to regular files.

    A manifest is untrusted input: its ``file`` must be a relative path inside the dataset
    folder (no ``..``, no absolute path, no symlink leading out of it) naming a regular file,
    so that a shard of ``/dev/zero`` or ``../../etc`` is refused before it is opened.
    """
    root = Path(root)
    name = entry["file"]
    path = root / name
    if Path(name).is_absolute() or ".." in Path(name).parts or "\0" in name:
        raise DatasetError(
            f"{root / 'manifest.json'}: shard path {name!r} of world {entry['name']!r} must be "
            "relative and inside the dataset folder"
        )
    if not path.exists():
        raise DatasetError(f"{path}: shard of world {entry['name']!r} is missing")
    real, base = path.resolve(), root.resolve()
    if not real.is_relative_to(base):
        raise DatasetError(
            f"{path}: shard of world {entry['name']!r} leads out of the dataset folder (to {real})"
        )
    if not real.is_file():
        raise DatasetError(f"{path}: shard of world {entry['name']!r} is not a regular file")
    return path


def verify_shard(root: Path, entry: dict[str, Any]) -> Path:
    """Path of a manifest entry's shard after checking where it lies (``shard_path``), that it
    exists and that its checksum matches."""
    path = shard_path(root, entry)
    if sha256_file(path) != entry["sha256"]:
        raise DatasetError(
            f"{path}: checksum differs from the manifest; the shard was altered or corrupted"
        )
    return path


def split_worlds(names: list[str], fractions: tuple[float, float, float], seed: int):
    """Assign world names to train/val/test (disjoint by world), shuffled by ``seed``.

    With three or more worlds every split gets at least one.
    """
    names = sorted(names)
    order = np.random.default_rng(seed).permutation(len(names))
    n = len(names)
    n_val = round(n * fractions[1])
    n_test = round(n * fractions[2])
    if n >= 3:
        n_val, n_test = max(n_val, 1), max(n_test, 1)
    n_val = min(n_val, max(n - 1, 0))
    n_test = min(n_test, max(n - 1 - n_val, 0))
    shuffled = [names[i] for i in order]
    return {
        "test": sorted(shuffled[:n_test]),
        "val": sorted(shuffled[n_test : n_test + n_val]),
        "train": sorted(shuffled[n_test + n_val :]),
    }
