"""Evaluation harness: any generator over any frames, per-frame metrics and timing, tables.

``run_evaluation`` makes one pass over the frames; for each frame every generator runs once at
batch size 1, timed around ``generate(obs)`` (its own preprocessing included), and the frame's
metrics (``metrics.evaluate_batch``) are recorded. Results go to ``out_dir`` as
``results.json`` (summary and per-frame records), ``per_frame.csv`` and ``table.md`` (the
paper's Table I columns plus ours), all written atomically.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr
from tqdm import tqdm

from mtgnav._io import atomic_write_json, atomic_write_text
from mtgnav.errors import MtgnavError
from mtgnav.evaluation.bootstrap import N_RESAMPLES, world_intervals
from mtgnav.generators.api import (
    FrameGenerator,
    TrajectoryGenerator,
    generate_for,
    make_generator,
)
from mtgnav.generators.frame import EvalFrame
from mtgnav.generators.peers import OracleGenerator
from mtgnav.geometry import pairwise_hausdorff
from mtgnav.metrics import evaluate_batch
from mtgnav.planning.safety import collision_share, visible_obstacles
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.classes import CLASS_NAMES
from mtgnav.world.grid import sample_field

METRICS = ("non_traversable", "coverage", "diversity", "min_fde", "all_covered")


AnyGenerator = TrajectoryGenerator | FrameGenerator


def frame_fields(frame: EvalFrame) -> dict[str, Any]:
    """What a record says about the frame itself, whatever the method."""
    field = frame.world.distance_field(frame.profile)
    return {
        "frame_id": frame.frame_id,
        "profile": frame.profile,
        "n_gt": len(frame.gt_paths),
        "clearance_m": float(sample_field(frame.world, field, frame.pose[:2])),
        "occlusion": float(frame.occlusion),
    }


def frame_metrics(
    frame: EvalFrame, trajectories: np.ndarray, step: float = 0.05, cover_threshold: float = 1.0
) -> dict[str, Any]:
    """Metrics of generated trajectories (K, T, 2) on one frame, as flat record fields."""
    gt = frame.gt_paths
    m = evaluate_batch(
        trajectories[None],
        gt[None],
        np.ones((1, len(gt)), bool),
        frame.pose[None],
        frame.world,
        frame.profile,
        step,
        cover_threshold,
    )
    rec: dict[str, Any] = {"k": len(trajectories)}
    rec |= {key: float(m[key][0]) for key in METRICS}
    rec["length_m"] = float(m["length"][0])
    for name, length in zip(CLASS_NAMES, m["class_length"][0], strict=True):
        rec[f"nt_length_{name}"] = float(length)
    return rec


class EvaluationError(MtgnavError, ValueError):
    """Nothing to evaluate, or generators that cannot be told apart."""


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch threads (unchanged for None), as bench_model.py does."""
    if n is None:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def evaluate_frames(
    generators: list[AnyGenerator],
    frames: Iterable[EvalFrame],
    step: float = 0.05,
    cover_threshold: float = 1.0,
    progress: bool = True,
    *,
    threads: int | None = 1,
    warmup: int = 3,
    total: int | None = None,
    sensor: SensorSpec | None = None,
    task: TaskSpec | None = None,
) -> list[dict[str, Any]]:
    """Per-frame records of every generator on every frame (one pass over the frames).

    Running time is measured as ``benchmarks/bench_model.py`` does: ``threads`` torch threads
    (1 by default; None leaves torch's setting), and ``warmup`` untimed calls of every
    generator on the first frame before timing starts. ``total`` sizes the progress bar.
    ``sensor`` and ``task`` (default: the spec defaults) give the scan timing and the robot
    radius of the "through visible obstacles" column (``planning.safety``).
    """
    names = [g.name for g in generators]
    if len(set(names)) != len(names):
        raise EvaluationError(f"generator names must be unique, got {names}")
    if threads is not None and threads < 1:
        raise EvaluationError(f"threads must be >= 1, got {threads}")
    if total is None and hasattr(frames, "__len__"):
        total = len(frames)  # type: ignore[arg-type]
    it = iter(frames)
    first = next(it, None)
    if first is None:
        return []
    with torch_threads(threads):
        for gen in generators:
            for _ in range(warmup):
                generate_for(gen, first)
        return _timed_records(
            generators,
            itertools.chain([first], it),
            step,
            cover_threshold,
            progress,
            total,
            sensor or SensorSpec(),
            task or TaskSpec(),
        )


def _timed_records(generators, frames, step, cover_threshold, progress, total, sensor, task):
    records = []
    bar = tqdm(frames, desc="evaluating", unit="frame", total=total, disable=not progress)
    for frame in bar:
        info = frame_fields(frame)
        obstacles = visible_obstacles(frame.observation, sensor)
        for gen in generators:
            t0 = time.perf_counter()
            out = generate_for(gen, frame)
            ms = (time.perf_counter() - t0) * 1e3
            # A frame generator (the oracle) reads the answer: no running time (paper: N/A).
            ms = math.nan if isinstance(gen, FrameGenerator) else ms
            metrics = frame_metrics(frame, out.trajectories, step, cover_threshold)
            metrics["visible_obstacle"] = collision_share(
                out.trajectories, obstacles, task.robot_radius, step
            )
            records.append(
                {"method": gen.name, **info, "time_ms": ms, **metrics, **_confidence(out, frame)}
            )
    return records


def _confidence(out: Any, frame: EvalFrame) -> dict[str, Any]:
    """Per-trajectory confidence and error (d_h to the nearest ground-truth path), for the
    check that low confidence goes with large error; empty without confidence or ground truth."""
    if out.confidence is None or len(frame.gt_paths) == 0:
        return {"confidence_k": [], "error_k": []}
    d = pairwise_hausdorff(out.trajectories, frame.gt_paths)  # (K, G)
    return {
        "confidence_k": [float(c) for c in out.confidence],
        "error_k": [float(e) for e in d.min(axis=1)],
    }


def confidence_error_correlation(rows: list[dict[str, Any]]) -> float:
    """Spearman rank correlation between uncertainty (minus confidence) and error, pooled
    over every trajectory of every frame; positive when confidence means something."""
    conf = [c for r in rows for c in r.get("confidence_k", [])]
    err = [e for r in rows for e in r.get("error_k", [])]
    if len(conf) < 3 or np.ptp(conf) == 0:
        return math.nan
    return float(spearmanr(-np.asarray(conf), np.asarray(err)).statistic)


def _nanstat(fn: Callable, values: list[float]) -> float:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(fn(v)) if len(v) else math.nan


def summarise(records: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per-method summary: frame means of the metrics (skipping undefined frames), running time
    median / p10 / p90 [ms], and the non-traversable length share of each class, pooled over
    all frames (so long paths weigh more)."""
    summary: dict[str, dict[str, Any]] = {}
    for method in dict.fromkeys(r["method"] for r in records):
        rows = [r for r in records if r["method"] == method]
        s: dict[str, Any] = {"frames": len(rows)}
        for key in METRICS:
            s[key] = _nanstat(np.mean, [r[key] for r in rows])
        s["visible_obstacle"] = _nanstat(
            np.mean, [r.get("visible_obstacle", math.nan) for r in rows]
        )
        times = [r["time_ms"] for r in rows]
        s["time_ms_median"] = _nanstat(np.median, times)
        s["time_ms_p10"] = _nanstat(lambda v: np.percentile(v, 10), times)
        s["time_ms_p90"] = _nanstat(lambda v: np.percentile(v, 90), times)
        lengths = {n: sum(r[f"nt_length_{n}"] for r in rows) for n in CLASS_NAMES}
        total = sum(lengths.values())
        for n in CLASS_NAMES:
            s[f"nt_share_{n}"] = lengths[n] / total if total > 0 else math.nan
        s["confidence_error_spearman"] = confidence_error_correlation(rows)
        summary[method] = s
    return summary


def _fmt(x: float, digits: int) -> str:
    return "N/A" if not math.isfinite(x) else f"{x:.{digits}f}"


def markdown_table(summary: dict[str, dict[str, Any]]) -> str:
    """The paper's Table I (Method | Non-traversable | Coverage | Diversity | Running time) with
    diversity in metres, plus min FDE, the all-covered share, the road share of the
    non-traversable length and the share of path length through visible obstacles."""
    head = (
        "| Method | Non-traversable | Coverage | Diversity [m] | Running time [ms] "
        "| min FDE [m] | All covered | Road share of NT | Through visible obstacles |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for method, s in summary.items():
        t = s["time_ms_median"]
        time_s = (
            "N/A"
            if not math.isfinite(t)
            else f"{t:.1f} ({s['time_ms_p10']:.1f}-{s['time_ms_p90']:.1f})"
        )
        cells = [
            method,
            _fmt(s["non_traversable"], 3),
            _fmt(s["coverage"], 3),
            _fmt(s["diversity"], 2),
            time_s,
            _fmt(s["min_fde"], 2),
            _fmt(s["all_covered"], 3),
            _fmt(s["nt_share_road"], 3),
            _fmt(s.get("visible_obstacle", math.nan), 3),
        ]
        rows.append("| " + " | ".join(cells) + " |\n")
    note = (
        "\nRunning time: median (p10-p90) per frame at batch size 1. Diversity: mean average-"
        "Hausdorff distance over ordered pairs of generated paths, in metres (the paper's "
        '"x1e9" unit is unexplained). The oracle row is the ground truth itself. Through '
        "visible obstacles: share of path length within the robot's radius of a return standing "
        "more than 0.25 m above the local ground in the frame's scans (mtgnav.planning.safety).\n"
    )
    return head + "".join(rows) + note


def write_results(
    out_dir: str | os.PathLike,
    records: list[dict[str, Any]],
    summary: dict[str, Any],
    intervals: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Path]:
    """Write results.json, per_frame.csv and table.md atomically; returns their paths.
    ``intervals`` (``world_intervals``) go to results.json's ``intervals``."""
    out = Path(out_dir)
    paths = {"json": out / "results.json", "csv": out / "per_frame.csv", "md": out / "table.md"}

    def clean(x: Any) -> Any:  # strict JSON has no NaN
        if isinstance(x, list):
            return [clean(v) for v in x]
        return None if isinstance(x, float) and not math.isfinite(x) else x

    body = {
        "summary": {m: {k: clean(v) for k, v in s.items()} for m, s in summary.items()},
        "frames": [{k: clean(v) for k, v in r.items()} for r in records],
    }
    if intervals is not None:
        body["intervals"] = {
            "method": "world-cluster percentile bootstrap, 95%, "
            f"{N_RESAMPLES} resamples of the worlds (seed 0)",
            **{m: {k: clean(v) for k, v in iv.items()} for m, iv in intervals.items()},
        }
    atomic_write_json(paths["json"], body)
    buf = io.StringIO()
    if records:
        writer = csv.DictWriter(buf, fieldnames=list(records[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(
            {k: " ".join(f"{x:.4g}" for x in v) if isinstance(v, list) else v for k, v in r.items()}
            for r in records
        )
    atomic_write_text(paths["csv"], buf.getvalue())
    atomic_write_text(paths["md"], markdown_table(summary))
    return paths


def run_evaluation(
    generators: list[AnyGenerator | str],
    frames_factory: Callable[[], Iterable[EvalFrame]] | Iterable[EvalFrame],
    out_dir: str | os.PathLike,
    include_ground_truth: bool = True,
    step: float = 0.05,
    cover_threshold: float = 1.0,
    progress: bool = True,
    *,
    threads: int | None = 1,
    warmup: int = 3,
    total: int | None = None,
    task: TaskSpec | None = None,
    sensor: SensorSpec | None = None,
) -> dict[str, dict[str, Any]]:
    """Evaluate generators (instances or registry names / checkpoint paths) over the frames and
    write the results to ``out_dir``; returns the per-method summary (timing: see
    ``evaluate_frames``). Names and paths are made for the frames' ``task`` and ``sensor``
    (``make_generator``: peers built for them, checkpoints of other specs refused).

    ``frames_factory`` is a callable returning an iterable of ``EvalFrame`` (or the iterable
    itself); it is consumed once. With ``include_ground_truth`` an oracle row comes first
    unless an oracle is already among the generators.
    """
    gens = [
        make_generator(g, task=task, sensor=sensor) if isinstance(g, str | os.PathLike) else g
        for g in generators
    ]
    if include_ground_truth and not any(isinstance(g, OracleGenerator) for g in gens):
        gens.insert(0, OracleGenerator())
    frames = frames_factory() if callable(frames_factory) else frames_factory
    records = evaluate_frames(
        gens,
        frames,
        step,
        cover_threshold,
        progress,
        threads=threads,
        warmup=warmup,
        total=total,
        sensor=sensor,
        task=task,
    )
    if not records:
        raise EvaluationError("no frames to evaluate")
    summary = summarise(records)
    write_results(out_dir, records, summary, world_intervals(records))
    return summary
