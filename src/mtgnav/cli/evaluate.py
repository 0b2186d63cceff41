"""``mtgnav eval`` and ``mtgnav quickstart``: Table I, figures and the report."""

from __future__ import annotations

import argparse
from pathlib import Path

from mtgnav.generators import registry


def cmd_eval(args: argparse.Namespace) -> int:
    from mtgnav.evaluation.harness import markdown_table
    from mtgnav.evaluation.report import evaluate_dataset

    summary = evaluate_dataset(
        args.generator or registry.names("table"),
        args.data,
        args.split,
        args.out,
        max_frames=args.max_frames,
        n_figure_frames=args.figure_frames,
        seed=args.seed,
        overwrite=args.overwrite,
        threads=args.threads,
    )
    print(markdown_table(summary))
    print(f"report: {args.out / 'report.md'}")
    return 0


def cmd_quickstart(args: argparse.Namespace) -> int:
    from mtgnav.quickstart import quickstart

    report = quickstart(args.out, train_minutes=args.train_minutes, retrain=args.retrain)
    print(f"report: {report}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    q = sub.add_parser(
        "eval",
        help="evaluate generators on a dataset split: Table I, figures, report",
        description=f"Run generators (registry names: {', '.join(registry.shipped_names())} "
        "use the shipped weights; "
        f"{', '.join(registry.evaluation_names()[len(registry.shipped_names()) :])}; or "
        "checkpoint folders) on a "
        "split and write results.json, per_frame.csv, table.md, figures and report.md.",
    )
    q.add_argument(
        "--generator",
        action="append",
        help="name, checkpoint folder or LABEL=checkpoint (repeatable); checkpoints are "
        f"labelled by their run folder (default: {', '.join(registry.names('table'))})",
    )
    q.add_argument("--data", type=Path, required=True, help="dataset folder")
    q.add_argument("--split", default="test", help="train, val, test or all (default test)")
    q.add_argument("--out", type=Path, required=True, help="output folder")
    q.add_argument(
        "--max-frames", type=int, help="evaluate a random subset of this size (default: all)"
    )
    q.add_argument("--figure-frames", type=int, default=2, help="frames per figure kind")
    q.add_argument("--seed", type=int, default=0, help="seed of the frame subset")
    q.add_argument(
        "--overwrite", action="store_true", help="replace earlier results in --out (and figures)"
    )
    q.add_argument(
        "--threads", type=int, default=1, help="torch threads while timing (as bench_model.py)"
    )
    q.set_defaults(func=cmd_eval)

    q = sub.add_parser(
        "quickstart",
        help="small dataset -> shipped (or quickly trained) models -> evaluation report",
        description="Build a small dataset of unseen procedural worlds, load the shipped "
        "weights (or train briefly with --retrain), evaluate them beside the classical peers "
        "and write the report with Table I and figures. Takes about 2 minutes on 2 CPU "
        "cores (plus 4 x --train-minutes with --retrain); rerunning resumes.",
    )
    q.add_argument(
        "--out",
        type=Path,
        default=Path("runs/quickstart"),
        help="output folder (default runs/quickstart; the report is eval/report.md)",
    )
    q.add_argument("--retrain", action="store_true", help="train the four variants afresh")
    q.add_argument(
        "--train-minutes", type=float, default=2.0, help="per variant, with --retrain (default 2)"
    )
    q.set_defaults(func=cmd_quickstart)
