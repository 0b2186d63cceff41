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
    # Built before the builder dropped them: unknown (None), not zero.
    out["solid_pose_samples_dropped"] = counts.get("solid_pose_samples")
    out["bytes_per_sample"] = counts["bytes"] / max(counts["samples"], 1)
    if "view_dropped_paths" in counts:  # built with the ground truth's view rule
        planned = counts["samples"] + counts["unreachable_frames"]
        dropped = counts["view_dropped_paths"]
        out["view_rule"] = {
            "dropped_paths": dropped,
            "share_of_paths": dropped / max(dropped + counts.get("raw_paths", 0), 1),
            "changed_frames": counts["view_changed_frames"],
            "share_of_frames": counts["view_changed_frames"] / max(planned, 1),
            "emptied_frames": counts["view_emptied_frames"],
        }
    return out


def format_stats(st: dict[str, Any]) -> str:
    """Human-readable text of ``dataset_stats``."""
    lines = [
        f"dataset {st['id']}: {st['worlds']} worlds, {st['samples']} samples, "
        f"{st['bytes_per_sample'] / 1000:.1f} kB per sample, "
        f"{st['unreachable_frames_excluded']} frames without a reachable target excluded, "
        + (
            f"{st['solid_pose_samples_dropped']} samples dropped for a pose inside a solid"
            if st.get("solid_pose_samples_dropped") is not None
            else "poses inside solids not counted (built before this check)"
        ),
        f"{'split':<6} {'worlds':>6} {'samples':>8} {'paths/sample':>12} "
        f"{'occluded':>9} {'people':>7}  paths-per-sample histogram",
    ]
    for split, s in st["splits"].items():
        hist = " ".join(f"{k}:{v}" for k, v in s["paths_per_sample_hist"].items())
        lines.append(
            f"{split:<6} {s['worlds']:>6} {s['samples']:>8} {s['paths_per_sample_mean']:>12.2f} "
            f"{s['share_occluded']:>9.1%} {s['share_with_people_in_view']:>7.1%}  {hist}"
        )
    if "view_rule" in st:
        v = st["view_rule"]
        lines.append(
            f"view rule: {v['dropped_paths']} candidate paths dropped ({v['share_of_paths']:.1%}: "
            f"turning around or ending outside the view), {v['changed_frames']} frames with "
            f"another covering set ({v['share_of_frames']:.1%}), {v['emptied_frames']} left "
            "without a path"
        )
    return "\n".join(lines)
