"""Training curves: validation coverage and non-traversable share against training minutes.

    .venv/bin/python benchmarks/plot_training.py runs/final/mtg runs/final/dlow ... \
        --out docs/figures/training.png

Reads each run's ``metrics.csv`` (written by ``mtgnav train``); prints the last row per run.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from matplotlib.figure import Figure

from mtgnav._io import atomic_path


def read_validation(run: Path) -> dict[str, list[float]]:
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    val = [r for r in rows if r.get("val/coverage")]
    return {
        "minutes": [float(r["minutes"]) for r in val],
        "step": [float(r["step"]) for r in val],
        "coverage": [float(r["val/coverage"]) for r in val],
        "nontraversable": [float(r["val/nontraversable"]) for r in val],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    fig = Figure(figsize=(9, 3.4))
    ax1, ax2 = fig.subplots(1, 2)
    for run in args.runs:
        v = read_validation(run)
        ax1.plot(v["minutes"], v["coverage"], marker="o", ms=3, label=run.name)
        ax2.plot(v["minutes"], v["nontraversable"], marker="o", ms=3, label=run.name)
        print(
            f"{run.name}: step {v['step'][-1]:.0f}, {v['minutes'][-1]:.1f} min, "
            f"val coverage {v['coverage'][-1]:.3f}, non-traversable {v['nontraversable'][-1]:.3f}"
        )
    ax1.set(xlabel="training minutes", ylabel="validation coverage", title="coverage")
    ax2.set(xlabel="training minutes", ylabel="share of path length", title="non-traversable")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")


if __name__ == "__main__":
    main()
