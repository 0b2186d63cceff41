"""How far to refine: non-traversable share and coverage of refined paths on validation frames.

Runs a checkpoint with a traversability head once on ``--frames`` random frames of a dataset
split (the validation split by default: the settings are chosen there, never on a test split
or the fresh benchmark), then refines its paths on its own predicted grid with each setting
of ``planning.refine.RefineConfig`` asked for and prints Table I's non-traversable rate and
coverage (``metrics.evaluate_batch`` on the true map) and the mean refinement time.

Run: ``python benchmarks/tune_refine.py runs/final/mtg/checkpoints/best --data data/default
--set steps=10 --set steps=20,step_size=0.2 ...`` (``--set`` takes RefineConfig fields).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from mtgnav.config import from_dict
from mtgnav.data.dataset import MTGDataset
from mtgnav.generators.api import TraversabilityGrid
from mtgnav.metrics import evaluate_batch
from mtgnav.models.checkpoint import load_model
from mtgnav.models.model import observation_to_batch
from mtgnav.planning.refine import RefineConfig, refine_paths


def parse_setting(text: str) -> RefineConfig:
    """``"steps=20,step_size=0.2"`` -> RefineConfig; "" -> the defaults."""
    fields = {}
    for item in filter(None, text.split(",")):
        key, value = item.split("=", 1)
        fields[key] = int(value) if key in ("steps", "samples") else float(value)
    return from_dict(RefineConfig, fields)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="RefineConfig fields, a,b=...")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, _ = load_model(args.checkpoint)
    if model.head_grid is None:
        raise SystemExit(f"{args.checkpoint}: the model has no traversability head")
    ds = MTGDataset(args.data, args.split, verify=False, fields=False)
    rng = np.random.default_rng(args.seed)
    idx = sorted(rng.choice(len(ds), min(args.frames, len(ds)), replace=False).tolist())
    frames = list(ds.iter_frames(idx))
    outs = [model.generate(observation_to_batch(f.observation, model.sensor)) for f in frames]
    paths = [o.trajectories[0].numpy() for o in outs]
    grids = [
        TraversabilityGrid(
            o.traversability[0, 0].numpy(), o.traversability[0, 1].numpy(), model.head_grid.frame
        )
        for o in outs
    ]
    settings = [("raw", None)] + [(s or "defaults", parse_setting(s)) for s in args.set or [""]]
    print(f"{len(frames)} frames of {args.data} {args.split}")
    print("| setting | non-traversable | coverage | refine ms |")
    print("|---|---|---|---|")
    for label, cfg in settings:
        nt, cov, ms = [], [], []
        for f, p, g in zip(frames, paths, grids, strict=True):
            t0 = time.perf_counter()
            q = p if cfg is None else refine_paths(p, g.sdf, g.frame, cfg)
            ms.append((time.perf_counter() - t0) * 1e3)
            m = evaluate_batch(q[None], f.gt_paths[None], None, f.pose[None], f.world, f.profile)
            nt.append(m["non_traversable"][0])
            cov.append(m["coverage"][0])
        print(f"| {label} | {np.mean(nt):.3f} | {np.nanmean(cov):.3f} | {np.mean(ms):.2f} |")


if __name__ == "__main__":
    main()
