"""Summary statistics of a dataset folder (``mtgnav data stats``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mtgnav.data.format import read_manifest, read_shard, verify_shard


def dataset_stats(root: str | Path) -> dict[str, Any]:
    """Samples per split, ground-truth paths per sample, occlusion share, size per sample."""
    root = Path(root)
    man = read_manifest(root)
    by_name = {w["name"]: w for w in man["worlds"]}
    out: dict[str, Any] = {"id": man.get("id"), "worlds": len(man["worlds"]), "splits": {}}
    for split, names in man["splits"].items():
        counts, occl, people = [], [], []
        for name in names:
            s = read_shard(verify_shard(root, by_name[name]))
            counts.append(np.diff(s.gt_offsets))
            occl.append(s.sample_occlusion)
            people.append(s.sample_people)
        c = np.concatenate(counts) if counts else np.zeros(0)
        o = np.concatenate(occl) if occl else np.zeros(0)
        p = np.concatenate(people) if people else np.zeros(0)
        out["splits"][split] = {
            "worlds": len(names),
            "samples": int(len(c)),
            "paths_per_sample_mean": float(c.mean()) if len(c) else 0.0,
            "paths_per_sample_hist": {
                int(k): int(v) for k, v in zip(*np.unique(c, return_counts=True), strict=True)
            },
            "share_occluded": float(np.mean(o > 0)) if len(o) else 0.0,
            "share_with_people_in_view": float(np.mean(p > 0)) if len(p) else 0.0,
        }
    counts = man["counts"]
    out["samples"] = counts["samples"]
    out["unreachable_frames_excluded"] = counts["unreachable_frames"]
    out["bytes_per_sample"] = counts["bytes"] / max(counts["samples"], 1)
    return out


def format_stats(st: dict[str, Any]) -> str:
    """Human-readable text of ``dataset_stats``."""
    lines = [
        f"dataset {st['id']}: {st['worlds']} worlds, {st['samples']} samples, "
        f"{st['bytes_per_sample'] / 1000:.1f} kB per sample, "
        f"{st['unreachable_frames_excluded']} frames without a reachable target excluded",
        f"{'split':<6} {'worlds':>6} {'samples':>8} {'paths/sample':>12} "
        f"{'occluded':>9} {'people':>7}  paths-per-sample histogram",
    ]
    for split, s in st["splits"].items():
        hist = " ".join(f"{k}:{v}" for k, v in s["paths_per_sample_hist"].items())
        lines.append(
            f"{split:<6} {s['worlds']:>6} {s['samples']:>8} {s['paths_per_sample_mean']:>12.2f} "
            f"{s['share_occluded']:>9.1%} {s['share_with_people_in_view']:>7.1%}  {hist}"
        )
    return "\n".join(lines)
