"""The evaluation report: Table I, the extra columns, figures and the settings, in one page.

``evaluate_dataset`` is what ``mtgnav eval`` and ``mtgnav quickstart`` run: it evaluates the
generators on a dataset split, draws the qualitative figures on frames chosen to show
junctions, narrow sidewalks and occlusions, and writes ``report.md`` beside the results.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

import mtgnav
from mtgnav._io import atomic_write_text, removed_on_error, writable_dir
from mtgnav.config import ConfigError
from mtgnav.evaluation.bootstrap import N_RESAMPLES
from mtgnav.evaluation.harness import markdown_table, run_evaluation
from mtgnav.figures import choose_frames, render_qualitative
from mtgnav.generators.api import make_labelled_generators
from mtgnav.world.classes import CLASS_NAMES

MAX_THREADS = 1024  # --threads: torch threads while timing
MAX_FIGURE_FRAMES = 100  # --figure-frames: frames per figure kind


def environment() -> dict[str, str]:
    """Versions and machine, for the report's settings section."""
    import torch

    return {
        "mtgnav": mtgnav.__version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "torch": torch.__version__,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.system()}",
        "processor": platform.processor() or "unknown",
    }


def _class_table(summary: dict[str, dict[str, Any]]) -> str:
    names = [n for n in CLASS_NAMES if n not in ("sidewalk", "crosswalk")]
    head = "| Method | " + " | ".join(names) + " |\n|---|" + "---|" * len(names) + "\n"
    rows = []
    for method, s in summary.items():
        cells = [
            "-"
            if not math.isfinite(s.get(f"nt_share_{n}", math.nan))
            else f"{s[f'nt_share_{n}']:.2f}"
            for n in names
        ]
        rows.append(f"| {method} | " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def _interval_table(intervals: dict[str, Any]) -> str:
    """Table I's metrics as 95% world-cluster bootstrap intervals, one row per method."""

    def cell(v: list[float | None], digits: int) -> str:
        lo, hi = v
        return "N/A" if lo is None or hi is None else f"{lo:.{digits}f}-{hi:.{digits}f}"

    head = (
        "| Method | Worlds | Non-traversable | Coverage | Diversity [m] | Running time [ms] "
        "| min FDE [m] | All covered |\n|---|---|---|---|---|---|---|---|\n"
    )
    rows = [
        f"| {m} | {iv['worlds']} | {cell(iv['non_traversable'], 3)} | {cell(iv['coverage'], 3)} "
        f"| {cell(iv['diversity'], 2)} | {cell(iv['time_ms_median'], 1)} "
        f"| {cell(iv['min_fde'], 2)} | {cell(iv['all_covered'], 3)} |\n"
        for m, iv in intervals.items()
        if isinstance(iv, dict)
    ]
    return head + "".join(rows)


def write_report(
    out_dir: str | Path,
    summary: dict[str, dict[str, Any]],
    settings: dict[str, Any],
    figures: list[str],
    intervals: dict[str, Any] | None = None,
) -> Path:
    """Write ``report.md`` (Markdown + PNGs beside it); returns its path. ``intervals``: the
    ``intervals`` of results.json (a 95% interval table follows Table I)."""
    out = Path(out_dir)
    conf = {
        m: s["confidence_error_spearman"]
        for m, s in summary.items()
        if math.isfinite(s.get("confidence_error_spearman", math.nan))
    }
    lines = [
        "# mtgnav evaluation report",
        "",
        "## Table I, rebuilt on the same data",
        "",
        markdown_table(summary),
        "Non-traversable: share of each trajectory's length (from the robot through its "
        "waypoints, sampled every 5 cm) on non-traversable cells of the true map, mean over K "
        "and frames. Coverage: mean over ground-truth paths of exp(-min_k d_h). Diversity: mean "
        "pairwise d_h between generated paths, in metres (the paper's 'x1e9' unit is "
        "unexplained, so we report metres). Running time: median (p10-p90) ms per frame at "
        "batch size 1, preprocessing of the raw scans included, after warm-up calls and with "
        "the thread count under Settings, on the machine below. "
        "All covered: share of frames where every ground-truth path has a generated path "
        "within 1 m d_h.",
        "",
    ]
    if intervals:
        lines += [
            "## 95% intervals (world-cluster bootstrap)",
            "",
            _interval_table(intervals),
            f"Each metric recomputed on {N_RESAMPLES} resamples of the worlds (with "
            "replacement, each world with all its frames: frames of one world are not "
            "independent); the central 95% of those values. One world gives no spread.",
            "",
        ]
    lines += [
        "## Where non-traversable length falls (share per class)",
        "",
        _class_table(summary),
    ]
    if conf:
        lines += [
            "## Does confidence mean something?",
            "",
            "Spearman rank correlation between each trajectory's uncertainty (minus its "
            "confidence) and its error (d_h to the nearest ground-truth path), pooled over all "
            "trajectories; positive is what we want.",
            "",
            "| Method | Spearman |",
            "|---|---|",
            *[f"| {m} | {c:+.3f} |" for m, c in conf.items()],
            "",
        ]
    if figures:
        lines += ["## Figures", ""]
        lines += [f"![{f}]({f})\n" for f in figures]
    lines += ["## Settings", "", "```"]
    lines += [f"{k}: {v}" for k, v in {**settings, **environment()}.items()]
    lines += ["```", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(lines))
    return path


# What evaluate_dataset writes; an earlier run's copies are what --overwrite removes.
OUTPUTS = ("results.json", "per_frame.csv", "table.md", "report.md")


def _prepare_out(out: Path, overwrite: bool) -> Path:
    """``out`` checked for earlier results: refused, or (``overwrite``) cleared of them."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: is a file, not a folder")
    earlier = [out / f for f in OUTPUTS if (out / f).exists()]
    if earlier and not overwrite:
        raise ConfigError(
            f"--out {out}: holds earlier results ({earlier[0].name}); pass --overwrite to "
            "replace them, or choose another folder"
        )
    if earlier:
        for path in [*earlier, *out.glob("*.png")]:
            path.unlink()
    return out


def evaluate_dataset(
    generators: list[str],
    data: str | Path,
    split: str,
    out_dir: str | Path,
    max_frames: int | None = None,
    n_figure_frames: int = 2,
    seed: int = 0,
    progress: bool = True,
    overwrite: bool = False,
    threads: int | None = 1,
) -> dict[str, dict[str, Any]]:
    """Evaluate named generators (registry names, checkpoint folders, or ``label=folder``) on
    a dataset split, write results, figures and ``report.md`` into ``out_dir``; returns the
    summary. A folder holding earlier results is refused unless ``overwrite`` (which first
    removes the earlier outputs, figures included). Timing uses ``threads`` torch threads."""
    from mtgnav.data.dataset import MTGDataset, manifest_specs
    from mtgnav.data.format import DatasetError, read_manifest

    if max_frames is not None and max_frames < 1:
        raise ConfigError(f"--max-frames {max_frames}: evaluate at least 1 frame")
    if threads is not None and threads < 1:
        raise ConfigError(f"--threads {threads}: time with at least 1 thread")
    if threads is not None and threads > MAX_THREADS:
        raise ConfigError(f"--threads {threads:,} exceeds the bound {MAX_THREADS}")
    if not 0 <= n_figure_frames <= MAX_FIGURE_FRAMES:
        raise ConfigError(
            f"--figure-frames {n_figure_frames:,} must lie in 0..{MAX_FIGURE_FRAMES} (the bound)"
        )
    out = _prepare_out(Path(out_dir), overwrite)
    # Every generator is made for the dataset's task and sensor: peers take them, a checkpoint
    # trained for others is refused naming the fields; this runs before the shards are read.
    task, sensor = manifest_specs(read_manifest(Path(data)), Path(data) / "manifest.json")
    gens = make_labelled_generators(list(generators), task, sensor)
    ds = MTGDataset(data, split, fields=False)  # frames only: no distance fields
    n = len(ds)
    if n == 0:
        raise DatasetError(
            f"{data}: split {split!r} has no samples (splits: "
            + ", ".join(f"{k} {len(v)} worlds" for k, v in ds.manifest["splits"].items())
            + "); choose another --split"
        )
    indices = list(range(n))
    if max_frames is not None and max_frames < n:
        rng = np.random.default_rng(seed)
        indices = sorted(rng.choice(n, max_frames, replace=False).tolist())
    writable_dir(out)
    # A failure half-way (a full disk) removes what this run wrote, so that the rerun is not
    # refused as "earlier results".
    with removed_on_error(out, (*OUTPUTS, "*.png")):
        summary = run_evaluation(
            gens,
            lambda: ds.iter_frames(indices),
            out,
            progress=progress,
            threads=threads,
            total=len(indices),
            task=task,
            sensor=sensor,
        )

        results = json.loads((out / "results.json").read_text())
        records = results["frames"]
        chosen = choose_frames(records, n=n_figure_frames)
        ids = list(dict.fromkeys(fid for kind in chosen.values() for fid in kind))
        by_id = {ds.sample_name(i): i for i in indices}
        kind_of = {}
        for kind, fids in chosen.items():
            for fid in fids:
                kind_of[fid] = kind_of.get(fid, "") + ("+" if fid in kind_of else "") + kind
        ids = [f for f in ids if f in by_id]
        frames = list(ds.iter_frames([by_id[f] for f in ids]))
        kinds = [kind_of[f] for f in ids]
        figures = render_qualitative(gens, frames, out, ds.task, kinds=kinds) if frames else []
        settings = {
            "data": str(data),
            "dataset id": ds.manifest_id,
            "split": split,
            "frames": len(indices),
            "frame sample seed": seed,
            "timing": f"{threads or 'default'} torch thread(s), 3 untimed warm-up calls per method",
            "generators": ", ".join(g.name for g in gens),
            "figure frames": ", ".join(f"{k}: {v}" for k, v in chosen.items()),
        }
        write_report(out, summary, settings, figures, results.get("intervals"))
    return summary
