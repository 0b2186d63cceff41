"""Dataset builder: worlds -> drives -> scans -> ground truth -> shards, in parallel over worlds.

``build_dataset`` is what ``mtgnav data synth`` (procedural campuses) and ``mtgnav data build``
(a user's map, split into areas) call. Each world is simulated independently from its own seed,
so the result is the same for a seed whatever the number of worker processes, and whether
they are local processes or Ray tasks on a cluster (``executor="ray"``, ``data/ray_build.py``).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
from pathlib import Path
from typing import Any

from tqdm import tqdm

import mtgnav
from mtgnav._io import atomic_write_json, writable_dir
from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.data.config import MAX_WORKERS, MAX_WORLDS, DatasetConfig, WorldSpec, world_seed
from mtgnav.data.format import (
    FORMAT,
    VERSION,
    DatasetError,
    finished_shard,
    manifest_id,
    read_manifest,
    settings_hash,
    split_worlds,
    write_shard,
)
from mtgnav.data.simulation import SOLID_STAT, VIEW_STATS, load_spec_world, simulate_world
from mtgnav.world.grid import SemanticMap

log = logging.getLogger(__name__)


EXECUTORS = ("local", "ray")  # where build_dataset runs the worlds: a process pool, a Ray cluster


def _build_one(
    args: tuple[WorldSpec, dict[str, Any], str, str], full_map: SemanticMap | None = None
) -> dict[str, Any]:
    """Build (or keep, when finished) one world's shard; its manifest entry."""
    spec, cfg_dict, out, settings_id = args
    cfg = from_dict(DatasetConfig, cfg_dict)
    path = Path(out) / "worlds" / f"{spec.name}.h5"
    entry = finished_shard(path, settings_id)
    if entry is None:
        world, drive_map = load_spec_world(spec, cfg, full_map)
        rec = simulate_world(world, spec.name, spec.seed, cfg, drive_map)
        try:
            entry = write_shard(rec, path, settings_id)
        except OSError as e:  # a full disk, a folder gone read-only: one message, nothing half
            raise DatasetError(
                f"{path}: cannot write the shard ({e.strerror or e}); nothing of it was kept. "
                "Free space (or fix the folder) and rerun the same command: finished worlds "
                "are kept"
            ) from e
    # A restored shard's sidecar lacks these; set them alike so a resumed build's manifest
    # equals an uninterrupted one's.
    entry["source"] = spec.map_path or "procedural"
    entry.pop("area", None)
    entry.pop("context", None)
    if spec.area is not None:
        entry["area"] = list(spec.area)
    if spec.context is not None:
        entry["context"] = list(spec.context)
    return entry


# NumPy picks its SIMD kernels by CPU when it loads: float32 sin differs in the last bits between
# its x86-64-v2 and v3 (AVX2) kernels on the development machine, and on AVX-512 (v4) machines
# float64 sin, cos, exp and log come from other kernels again. A world's drive, scans and ground
# truth, and so a dataset's id, would depend on the machine. The processes that build worlds
# load NumPy with only its x86-64-v2 baseline kernels, which every x86-64 machine it runs on has.
PORTABLE_NUMPY = {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"}


@contextlib.contextmanager
def _environment(values: dict[str, str]):
    """Set environment variables (for processes started inside), restore them afterwards."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker_init() -> None:
    # One process per world: keep each process single-threaded.
    import numba

    numba.set_num_threads(1)


def build_dataset(
    cfg: DatasetConfig,
    specs: list[WorldSpec],
    out: str | Path,
    workers: int | None = None,
    extra: dict[str, Any] | None = None,
    progress: bool = True,
    executor: str = "local",
    address: str | None = None,
    test_only: bool = False,
) -> dict[str, Any]:
    """Build (or resume) a dataset of ``specs`` into ``out``; returns the manifest.

    ``test_only``: every world goes to the test split (a benchmark, e.g. ``fresh_specs``).

    Shards already finished with the same settings are kept; a folder built with other
    settings is refused rather than mixed. The manifest is written last, atomically.
    ``executor``: "local" (a process pool of ``workers``) or "ray" (one task per world on the
    Ray cluster at ``address``, see ``data/ray_build.py``); both give the same dataset and id.
    """
    out = Path(out)
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if address is not None and executor != "ray":
        raise ConfigError(f"--address {address}: a Ray cluster's address needs --executor ray")
    if not specs:
        raise ConfigError(f"{out}: no worlds to build (ask for at least one world or area)")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers {workers:,} must lie in 1..{MAX_WORKERS} (the bound)")
    settings = to_dict(cfg) | ({"source": extra} if extra else {})
    sid = settings_hash(settings)
    if (out / "manifest.json").exists():
        _check_rerun(out, sid, specs)
    if executor == "ray":
        from mtgnav.data.ray_build import import_ray

        import_ray()  # a missing extra fails here, before anything is built
    writable_dir(out / "worlds", what="--out")
    # Ray tasks run on other nodes: the path they write to must not depend on their cwd.
    where = str(out.resolve()) if executor == "ray" else str(out)
    jobs = [(s, to_dict(cfg), where, sid) for s in specs]
    entries: list[dict[str, Any]] = []
    # The bar (with total and ETA) is closed on an error too, so the error gets its own line;
    # a worker's error ends the pool (terminate), finished shards stay for the rerun.
    with tqdm(total=len(jobs), desc="worlds", unit="world", disable=not progress) as bar:
        if executor == "ray":
            from mtgnav.data.ray_build import run_on_ray

            for entry in run_on_ray(jobs, address, workers):
                entries.append(entry)
                bar.update()
        else:
            processes = max(1, min(workers or os.cpu_count() or 1, len(specs)))
            # spawn, not fork: forking a process whose numba/OpenMP threads already ran can
            # deadlock. Even one worker is a process of its own, whose NumPy the environment
            # of PORTABLE_NUMPY sets up (this process's NumPy is already loaded).
            ctx = mp.get_context("spawn")
            with _environment(PORTABLE_NUMPY), ctx.Pool(processes, _worker_init) as pool:
                for entry in pool.imap_unordered(_build_one, jobs):
                    entries.append(entry)
                    bar.update()
    entries.sort(key=lambda e: e["name"])
    empty = [e["name"] for e in entries if e["n_samples"] == 0]
    kept = [e["name"] for e in entries if e["n_samples"] > 0]
    if test_only:
        splits = {"test": kept, "val": [], "train": []}
    else:
        splits = split_worlds(kept, cfg.split, cfg.seed)
    missing = [k for k in ("train", "val", "test") if not splits[k]]
    if missing and not test_only:
        log.warning(
            "%s: %d world(s) with samples give no %s split (every split needs its own worlds: "
            "build 3 or more); training without a val split keeps no best checkpoint",
            out,
            len(entries) - len(empty),
            " and no ".join(missing),
        )
    man = make_manifest(cfg, settings, sid, entries, splits)
    atomic_write_json(out / "manifest.json", man)
    return man


def make_manifest(
    cfg: DatasetConfig,
    settings: dict[str, Any],
    sid: str,
    entries: list[dict[str, Any]],
    splits: dict[str, list[str]],
) -> dict[str, Any]:
    """The manifest of a dataset of ``entries`` (shard records, sorted by name) and ``splits``
    built with ``cfg``, its id included; every builder (procedural, map areas, bags) writes it."""
    geometry = cfg.sensor.geometry()
    man = {
        "format": FORMAT,
        "version": VERSION,
        "mtgnav_version": mtgnav.__version__,
        "settings": settings,
        "settings_id": sid,
        "task": to_dict(cfg.task),
        "sensor": to_dict(cfg.sensor),
        "lidar": {
            "elevations": geometry.elevations.tolist(),
            "azimuths_first_last_count": [
                float(geometry.azimuths[0]),
                float(geometry.azimuths[-1]),
                len(geometry.azimuths),
            ],
        },
        "worlds": entries,
        "splits": splits,
        "counts": {
            "worlds": len(entries),
            "samples": int(sum(e["n_samples"] for e in entries)),
            "scans": int(sum(e["n_scans"] for e in entries)),
            "gt_paths": int(sum(e["n_gt_paths"] for e in entries)),
            "unreachable_frames": int(sum(e["stats"]["unreachable_frames"] for e in entries)),
            **{
                k: int(sum(e["stats"].get(k, 0) for e in entries))
                for k in ("raw_paths", SOLID_STAT, *VIEW_STATS)
            },
            "bytes": int(sum(e["bytes"] for e in entries)),
            "empty_worlds": [e["name"] for e in entries if e["n_samples"] == 0],
            **{f"{k}_samples": _split_samples(entries, v) for k, v in splits.items()},
        },
    }
    man["id"] = manifest_id(man)
    return man


def _check_rerun(out: Path, sid: str, specs: list[WorldSpec]) -> None:
    """Refuse to rebuild ``out`` with other settings or other worlds (which would silently
    resize the dataset and redraw its splits); the same command resumes or is a no-op."""
    old = read_manifest(out)
    if old.get("settings_id") != sid:
        raise DatasetError(
            f"{out}: already holds a dataset built with other settings "
            f"(settings id {old.get('settings_id')} vs {sid}); choose another --out"
        )
    had = [w["name"] for w in old["worlds"]]
    want = sorted(s.name for s in specs)
    if had != want:
        raise DatasetError(
            f"{out}: already holds a dataset of {len(had)} worlds; this build asks for "
            f"{len(want)} ({', '.join(sorted(set(want) ^ set(had))[:3])} ... differ), which would "
            "change its size and redraw its splits; rerun with the same --worlds/--areas or "
            "choose another --out"
        )


def _split_samples(entries: list[dict[str, Any]], names: list[str]) -> int:
    return int(sum(e["n_samples"] for e in entries if e["name"] in names))


def synth_specs(n_worlds: int, seed: int) -> list[WorldSpec]:
    """Specs of ``n_worlds`` procedural campuses."""
    if n_worlds < 1:
        raise ConfigError(f"--worlds {n_worlds}: build at least 1 world (3 or more for splits)")
    if n_worlds > MAX_WORLDS:
        raise ConfigError(f"--worlds {n_worlds:,} exceeds the bound {MAX_WORLDS:,}")
    return [WorldSpec(f"campus-{i:04d}", world_seed(seed, i)) for i in range(n_worlds)]


# The fresh benchmark: test-only worlds from two seeds that no development run, test, benchmark
# or document used before it (docs/data.md), built by ``mtgnav data fresh``. Nothing may be tuned
# on it; a new benchmark takes new seeds.
FRESH_SEEDS = (60913, 81457)
FRESH_WORLDS_PER_SEED = 12


def fresh_specs(seeds: tuple[int, ...] = FRESH_SEEDS, per_seed: int = FRESH_WORLDS_PER_SEED):
    """Specs of the fresh benchmark's worlds: ``per_seed`` campuses of each seed, named
    ``fresh<seed>-<i>``, seeded as ``data synth --seed <seed>`` seeds its first worlds."""
    if per_seed < 1:
        raise ConfigError(f"fresh benchmark: per_seed {per_seed} must be >= 1")
    return [
        WorldSpec(f"fresh{seed}-{i:02d}", world_seed(seed, i))
        for seed in seeds
        for i in range(per_seed)
    ]
