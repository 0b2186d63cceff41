"""Memorisation benchmark (issue 9, step 1): how precisely can MTG fit 64 frames it trains on?

A CVAE with five decoders should reproduce 64 training frames almost exactly; where it does
not, something in the model, the loss or the training caps its precision. This trains the
default MTG config (``config_for_variant("mtg")``) on 64 fixed frames of a dataset's train split
(``numpy.random.default_rng(123).permutation(len(train))[:64]``, as the probe in
``shared/notes/memorisation-probe.md``), then generates on the same 64 frames
(``MTGModel.generate``: eval mode, fixed noise) and reports Table I's per-frame metrics through
``training.loop.trajectory_metrics``: coverage (mean per frame of the mean over its ground-truth
paths of exp(-min_k d_h)) and the non-traversable share of path length. Two diagnostics beside
them: "shape coverage", the same coverage with every path (generated and ground truth)
densified to 10 points per segment, so that waypoint spacing no longer counts, only shape. Printed
once: the ceiling that K = 5 paths set on frames with more than 5 ground-truth paths, and the
share of the ground truth's own hinge samples within the traversability margin (where that
term would pull a perfect fit off it). Results and their reading: ``docs/memorisation.md``.

Each row is a named ablation, or several joined by ``+`` (with ``key=value`` overrides among
them, such as ``max_steps=3000`` or ``seed=1``); an ablation is a list of overrides of
the ``TrainConfig`` (``lr=3e-4``, ``model.gru_hidden=256``, ``loss.kl=0``) or of this
benchmark's own ``MemoriseConfig`` (``bench.noise=false``, ``bench.init=shipped``), never a
code fork. ``--set`` adds overrides to every row.

Run: ``.venv/bin/python benchmarks/bench_memorise.py --steps 1000 --ablation default
--ablation recon-only`` (``--list`` shows the ablations). One torch thread by default: the
minutes in the table are those of one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from mtgnav.config import apply_overrides, from_dict, to_dict
from mtgnav.data.dataset import MTGDataset, collate
from mtgnav.metrics_torch import coverage_rate
from mtgnav.models import compute_loss, make_model
from mtgnav.models.checkpoint import load_weights_into
from mtgnav.models.config import LossConfig
from mtgnav.models.losses import densify, sample_grid
from mtgnav.training import config_for_variant
from mtgnav.training.config import TrainConfig, train_config_from_data
from mtgnav.training.loop import trajectory_metrics

SHIPPED = Path(__file__).resolve().parents[1] / "src/mtgnav/assets/checkpoints/mtg"
FRAME_SEED = 123  # the probe's frame choice
SHAPE_POINTS = 10  # points per segment of the spacing-free "shape coverage"

# The terms the probe found to cost memorised coverage, all off: a bare reconstruction fit.
_RECON_ONLY = (
    "bench.noise=false",
    "loss.kl=0",
    "loss.diversity=0",
    "loss.traversability=0",
    "loss.final=0",
)

ABLATIONS: dict[str, tuple[str, ...]] = {
    "default": (),
    "no-noise": ("bench.noise=false",),
    "kl0": ("loss.kl=0",),
    "no-noise-kl0": ("bench.noise=false", "loss.kl=0"),
    "no-diversity": ("loss.diversity=0",),
    "no-traversability": ("loss.traversability=0",),
    "no-final": ("loss.final=0",),
    "margin0.3": ("loss.traversability_margin=0.3",),  # the robot radius, no clearance
    "recon-only": _RECON_ONLY,
    "linear-steps": ("model.step_head=linear",),
    "feedback": ("model.decoder_input=previous",),
    # The defaults before release 3 (the rows of docs/memorisation.md's first table were run
    # with both): average-Hausdorff reconstruction and a constant learning rate.
    "hausdorff": ("loss.reconstruction_mode=coverage",),
    "constant-lr": ("lr_schedule=constant",),
    "ade": ("loss.reconstruction_mode=nearest",),
    "cosine": ("lr_schedule=cosine",),
    "unique": ("loss.assignment=unique",),
    "lr3e-4": ("lr=3e-4",),
    "lr3e-3": ("lr=3e-3",),
    "wide": (
        "model.decoder_hidden=[256]",
        "model.gru_hidden=256",
        "model.output_hidden=[128]",
        "model.cond_dim=256",
        "model.condition_hidden=[512]",
    ),
    "shipped": ("bench.init=shipped",),
}


@dataclass
class MemoriseConfig:
    """What the benchmark sets beyond the ``TrainConfig`` (overridden as ``bench.<field>``)."""

    init: Literal["scratch", "shipped"] = "scratch"  # shipped: start from the released mtg
    noise: bool = True  # fresh latent noise in training (False: the fixed noise of generate)
    eval_every: int = 250  # [steps] coverage on the 64 frames along the way; 0: at the end only


@dataclass
class Row:
    """One trained ablation: its settings and what it memorised."""

    name: str
    overrides: list[str]
    steps: int
    minutes: float
    coverage: float
    nontraversable: float
    shape_coverage: float
    curve: list[tuple[int, float]]


def split_overrides(
    overrides: list[str], steps: int, seed: int
) -> tuple[TrainConfig, MemoriseConfig]:
    """The ``TrainConfig`` of the default mtg variant and the ``MemoriseConfig`` with
    ``overrides`` applied; ``bench.``-prefixed ones go to the latter."""
    bench = [o.removeprefix("bench.") for o in overrides if o.startswith("bench.")]
    train = [o for o in overrides if not o.startswith("bench.")]
    base = to_dict(config_for_variant("mtg", max_steps=steps, seed=seed))
    cfg = train_config_from_data(base, train, where="ablation")
    mem = from_dict(MemoriseConfig, apply_overrides(to_dict(MemoriseConfig()), bench), "bench")
    return cfg, mem


def load_frames(data: str, n: int) -> tuple[MTGDataset, dict[str, torch.Tensor]]:
    """The train split and the collated batch of its ``n`` benchmark frames."""
    ds = MTGDataset(data, "train")
    idx = np.random.default_rng(FRAME_SEED).permutation(len(ds))[:n]
    return ds, collate([ds[int(i)] for i in idx])


def _take(batch: dict[str, torch.Tensor], idx: torch.Tensor) -> dict[str, torch.Tensor]:
    return {k: v[idx] for k, v in batch.items()}


def evaluate(model, batch: dict[str, torch.Tensor], grid, chunk: int = 32) -> dict[str, float]:
    """Mean per frame of coverage, non-traversable rate and shape coverage of ``generate``."""
    cov = nt = shape = 0.0
    n = batch["gt_paths"].shape[0]
    for s in range(0, n, chunk):
        part = _take(batch, torch.arange(s, min(s + chunk, n)))
        traj = model.generate(part).trajectories
        m = trajectory_metrics(traj, part["gt_paths"], part["gt_mask"], part["dist_field"], grid)
        cov, nt = cov + float(m["coverage"]), nt + float(m["nontraversable"])
        dense_gt, dense = densify(part["gt_paths"], SHAPE_POINTS), densify(traj, SHAPE_POINTS)
        shape += float(coverage_rate(dense_gt, dense, part["gt_mask"]).nansum())
    return {"coverage": cov / n, "nontraversable": nt / n, "shape_coverage": shape / n}


def k_ceiling(batch: dict[str, torch.Tensor], k: int) -> float:
    """Coverage if every frame's K paths sat exactly on K of its ground-truth paths and the
    rest scored 0: the bound that frames with more than K paths set (an upper bound on it)."""
    g = batch["gt_mask"].sum(-1).float()
    return float((torch.clamp(k / g, max=1.0)).mean())


def ground_truth_clearance(batch: dict[str, torch.Tensor], grid, loss: LossConfig) -> float:
    """Share of the ground truth's own traversability samples (``loss.traversability_samples``
    per segment) closer than ``loss.traversability_margin`` to non-traversable ground: where the
    hinge pulls a path that sits exactly on the ground truth away from it."""
    pts = densify(batch["gt_paths"], loss.traversability_samples)  # (B, G, T n, 2)
    d = sample_grid(batch["dist_field"], pts, grid)  # (B, G, T n)
    mask = batch["gt_mask"][..., None].expand_as(d)
    return float((d[mask] < loss.traversability_margin).float().mean())


def run_row(
    name: str,
    overrides: list[str],
    ds: MTGDataset,
    batch: dict[str, torch.Tensor],
    steps: int,
    seed: int,
) -> Row:
    """Train one ablation from its initial weights on ``batch`` and evaluate it there;
    ``steps`` and ``seed`` are the defaults that its ``max_steps`` and ``seed`` may override."""
    cfg, mem = split_overrides(overrides, steps, seed)
    steps = cfg.max_steps or steps
    torch.manual_seed(cfg.seed)
    model = make_model(cfg.model, ds.sensor, ds.task, ds.grid)
    if mem.init == "shipped":
        load_weights_into(model, SHIPPED)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    clip = cfg.grad_clip if cfg.grad_clip is not None else math.inf
    n = batch["gt_paths"].shape[0]
    gen = torch.Generator().manual_seed(cfg.seed)
    order = torch.empty(0, dtype=torch.long)
    curve: list[tuple[int, float]] = []
    t0 = time.monotonic()
    for step in range(1, steps + 1):
        if len(order) < cfg.batch_size:
            order = torch.cat([order, torch.randperm(n, generator=gen)])
        idx, order = order[: cfg.batch_size], order[cfg.batch_size :]
        for group in opt.param_groups:
            group["lr"] = cfg.lr_at(step - 1, steps)
        part = _take(batch, idx)
        out = model(part, sample=mem.noise)
        loss, _ = compute_loss(out, part, cfg.loss, ds.grid)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
        opt.step()
        if mem.eval_every and step % mem.eval_every == 0 and step < steps:
            curve.append((step, evaluate(model, batch, ds.grid)["coverage"]))
    minutes = (time.monotonic() - t0) / 60.0
    final = evaluate(model, batch, ds.grid)
    curve.append((steps, final["coverage"]))
    return Row(name, overrides, steps, minutes, curve=curve, **final)


def table(rows: list[Row]) -> str:
    """Markdown table of the rows."""
    lines = [
        "| ablation | steps | minutes | coverage | NT | shape coverage | coverage along the way |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        curve = ", ".join(f"{s}: {c:.3f}" for s, c in r.curve[:-1])
        lines.append(
            f"| {r.name} | {r.steps} | {r.minutes:.1f} | {r.coverage:.3f} | "
            f"{r.nontraversable:.3f} | {r.shape_coverage:.3f} | {curve} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default="data/default", help="dataset folder")
    parser.add_argument(
        "--ablation",
        action="append",
        help="a row: names from --list and key=value overrides joined by '+', e.g. "
        "'ade+cosine+max_steps=3000' (repeatable; default: 'default')",
    )
    parser.add_argument("--set", action="append", default=[], help="override for every row")
    parser.add_argument(
        "--steps", type=int, default=1000, help="optimiser steps per row (max_steps=N in a row)"
    )
    parser.add_argument("--frames", type=int, default=64, help="train frames to memorise")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--json", type=Path, help="also write the rows to this JSON file")
    parser.add_argument("--list", action="store_true", help="list the named ablations")
    args = parser.parse_args()
    if args.list:
        for name, overrides in ABLATIONS.items():
            print(f"{name:20s} {' '.join(overrides) or '(the default mtg config)'}")
        return
    torch.set_num_threads(args.threads)
    rows_spec = []
    for spec in args.ablation or ["default"]:
        parts = spec.split("+")
        unknown = [p for p in parts if "=" not in p and p not in ABLATIONS]
        if unknown:
            parser.error(f"unknown ablation(s) {unknown}; see --list")
        overrides = [o for p in parts for o in (ABLATIONS[p] if p in ABLATIONS else (p,))]
        rows_spec.append((spec, overrides + args.set))
    for _, overrides in rows_spec:  # refuse a bad override before any training
        split_overrides(overrides, args.steps, args.seed)
    ds, batch = load_frames(args.data, args.frames)
    loss = config_for_variant("mtg").loss
    print(
        f"{batch['gt_paths'].shape[0]} frames of {args.data} train, "
        f"{int(batch['gt_mask'].sum())} ground-truth paths; "
        f"K = {ds.task.k} caps coverage at {k_ceiling(batch, ds.task.k):.3f}; "
        f"{ground_truth_clearance(batch, ds.grid, loss):.1%} of the ground truth's own "
        f"traversability samples lie within the {loss.traversability_margin} m margin"
    )
    rows: list[Row] = []
    for name, overrides in rows_spec:
        rows.append(run_row(name, overrides, ds, batch, args.steps, args.seed))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps([dataclasses.asdict(r) for r in rows], indent=1))
    print(table(rows))


if __name__ == "__main__":
    main()
