"""Training curves: validation coverage, non-traversable share and head IoU against steps.

    .venv/bin/python benchmarks/plot_training.py runs/final/mtg runs/final/dlow ... \
        --out docs/figures/training.png

Reads each run's ``metrics.csv`` (written by ``mtgnav train``) and marks the step of its best
checkpoint (``checkpoints/best/checkpoint.json``: the highest validation coverage, what
``scripts/train_pretrained.sh`` ships); prints the last and the best row per run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from matplotlib.figure import Figure

from mtgnav._io import atomic_path


def _float(text: str | None) -> float:
    return float(text) if text else math.nan


def read_validation(run: Path) -> dict[str, list[float]]:
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    val = [r for r in rows if r.get("val/coverage")]
    return {
        "minutes": [float(r["minutes"]) for r in val],
        "step": [float(r["step"]) for r in val],
        "coverage": [float(r["val/coverage"]) for r in val],
        "nontraversable": [float(r["val/nontraversable"]) for r in val],
        "head_iou": [_float(r.get("val/head_iou")) for r in val],
    }


def best_step(run: Path) -> int | None:
    meta = run / "checkpoints" / "best" / "checkpoint.json"
    return int(json.loads(meta.read_text())["step"]) if meta.is_file() else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    fig = Figure(figsize=(13, 3.4))
    axes = fig.subplots(1, 3)
    keys = ("coverage", "nontraversable", "head_iou")
    for run in args.runs:
        v = read_validation(run)
        best = best_step(run)
        for ax, key in zip(axes, keys, strict=True):
            (line,) = ax.plot(v["step"], v[key], marker="o", ms=3, label=run.name)
            if best is not None and best in v["step"]:
                i = v["step"].index(best)
                ax.plot(best, v[key][i], marker="*", ms=12, c=line.get_color(), mec="k")
        i = v["step"].index(best) if best in v["step"] else -1
        print(
            f"{run.name}: last step {v['step'][-1]:.0f} ({v['minutes'][-1]:.1f} min); best step "
            f"{v['step'][i]:.0f}: val coverage {v['coverage'][i]:.3f}, non-traversable "
            f"{v['nontraversable'][i]:.3f}, head IoU {v['head_iou'][i]:.3f}"
        )
    titles = ("coverage", "non-traversable share of path length", "head IoU (15 m ahead)")
    for ax, title in zip(axes, titles, strict=True):
        ax.set(xlabel="training step", title=f"validation {title}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, title="star: shipped (best) step", title_fontsize=7)
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")


if __name__ == "__main__":
    main()
