"""World-cluster bootstrap intervals of Table I's metrics.

Frames of one world share its layout, its materials and its drive, so they are not independent
draws: an interval from resampling frames is too narrow. ``world_intervals`` resamples whole
worlds (with replacement, each world bringing all its frames) and recomputes each metric as
``summarise`` does (the frame mean, skipping undefined frames; the median running time); the
interval is the central ``level`` share of those resampled values (percentile bootstrap).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# Table I's metrics (plus min FDE and the all-covered share of its extra columns) with their
# record key and how summarise reduces them over frames.
INTERVAL_METRICS = {
    "non_traversable": ("non_traversable", "mean"),
    "coverage": ("coverage", "mean"),
    "diversity": ("diversity", "mean"),
    "min_fde": ("min_fde", "mean"),
    "all_covered": ("all_covered", "mean"),
    "time_ms_median": ("time_ms", "median"),
}
N_RESAMPLES = 2000


def world_of(frame_id: str) -> str:
    """The world a frame belongs to: its id up to the last ``/`` (``world/00042``)."""
    return frame_id.rsplit("/", 1)[0]


def world_intervals(
    records: list[dict[str, Any]],
    n_resamples: int = N_RESAMPLES,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, dict[str, Any]]:
    """Per method: ``{metric: [lo, hi]}`` for every metric of INTERVAL_METRICS, plus
    ``worlds`` (how many were resampled). Every method sees the same world draws (one generator
    seeded ``seed`` per method), so intervals of methods on the same frames are comparable.
    One world gives a zero-width interval; a metric undefined on every frame gives NaN."""
    if n_resamples < 1 or not 0 < level < 1:
        raise ValueError(
            f"n_resamples must be >= 1 and level in (0, 1), got {n_resamples}, {level}"
        )
    tail = 100 * (1 - level) / 2
    out: dict[str, dict[str, Any]] = {}
    for method in dict.fromkeys(r["method"] for r in records):
        rows = [r for r in records if r["method"] == method]
        worlds = sorted({world_of(r["frame_id"]) for r in rows})
        index = {w: i for i, w in enumerate(worlds)}
        of = np.array([index[world_of(r["frame_id"])] for r in rows])
        n = len(worlds)
        draws = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
        weight = np.stack([np.bincount(d, minlength=n) for d in draws])  # (B, n) copies per world
        res: dict[str, Any] = {"worlds": n}
        for name, (key, how) in INTERVAL_METRICS.items():
            v = np.array([r.get(key, math.nan) for r in rows], dtype=np.float64)
            ok = np.isfinite(v)
            if not ok.any():
                res[name] = [math.nan, math.nan]
                continue
            if how == "mean":
                sums = np.bincount(of[ok], weights=v[ok], minlength=n)
                counts = np.bincount(of[ok], minlength=n).astype(np.float64)
                num, den = (weight * sums).sum(axis=1), (weight * counts).sum(axis=1)
                stats = np.where(den > 0, num / np.maximum(den, 1), np.nan)
            else:
                per_world = [v[ok & (of == i)] for i in range(n)]
                stats = np.array(
                    [_median([per_world[i] for i in d]) for d in draws], dtype=np.float64
                )
            lo, hi = np.nanpercentile(stats, [tail, 100 - tail])
            res[name] = [float(lo), float(hi)]
        out[method] = res
    return out


def _median(parts: list[np.ndarray]) -> float:
    v = np.concatenate(parts)
    return float(np.median(v)) if len(v) else math.nan
