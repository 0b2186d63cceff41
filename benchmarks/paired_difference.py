"""Is one method ahead of another on the same frames? A paired world-cluster bootstrap.

Reads the ``results.json`` of one ``mtgnav eval`` run (per-frame records of every method on the
same frames) and, for each pair ``A-B`` asked for, resamples whole worlds with replacement (each
world bringing all its frames, as ``mtgnav.evaluation.bootstrap`` does) and recomputes the
difference of the frame means of A and B on the resampled frames. The 95% interval of that
difference says whether A is ahead: an interval that holds 0 is no measurable difference. Pairing
(the same world draws for both methods) removes the share of the spread that the worlds' own
difficulty causes, so this interval is narrower than comparing the two methods' own intervals.

Run: ``python benchmarks/paired_difference.py out/eval-fresh/results.json --pair mtg,mtg1
--pair "mtg + refined,mtg"``.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from mtgnav.evaluation.bootstrap import world_of

METRICS = ("non_traversable", "coverage", "diversity", "min_fde")


def paired_interval(
    records: list[dict], a: str, b: str, metric: str, n: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """(A - B on all frames, 2.5%, 97.5% percentiles of the world-resampled A - B) of the frame
    mean of ``metric``; frames where either method's value is undefined are skipped."""
    by = {m: {r["frame_id"]: r.get(metric) for r in records if r["method"] == m} for m in (a, b)}
    frames = [
        f
        for f in by[a]
        if f in by[b] and all(v is not None and math.isfinite(v) for v in (by[a][f], by[b][f]))
    ]
    if not frames:
        return math.nan, math.nan, math.nan
    worlds = sorted({world_of(f) for f in frames})
    index = {w: i for i, w in enumerate(worlds)}
    of = np.array([index[world_of(f)] for f in frames])
    diff = np.array([by[a][f] - by[b][f] for f in frames])
    k = len(worlds)
    sums = np.bincount(of, weights=diff, minlength=k)
    counts = np.bincount(of, minlength=k).astype(np.float64)
    draws = np.random.default_rng(seed).integers(0, k, size=(n, k))
    weight = np.stack([np.bincount(d, minlength=k) for d in draws])  # (n, k)
    stats = (weight * sums).sum(1) / (weight * counts).sum(1)
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return float(diff.mean()), float(lo), float(hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json of one mtgnav eval run")
    ap.add_argument("--pair", action="append", required=True, help="A,B (two method names)")
    ap.add_argument("--resamples", type=int, default=2000)
    args = ap.parse_args()
    with open(args.results) as f:
        records = json.load(f)["frames"]
    print("| A - B | metric | difference | 95% interval (paired world bootstrap) |")
    print("|---|---|---|---|")
    for pair in args.pair:
        a, b = pair.split(",", 1)
        for metric in METRICS:
            d, lo, hi = paired_interval(records, a, b, metric, args.resamples)
            print(f"| {a} - {b} | {metric} | {d:+.4f} | [{lo:+.4f}, {hi:+.4f}] |")


if __name__ == "__main__":
    main()
