"""``mtgnav train``: train a generator."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from mtgnav.generators.registry import shipped_names


def cmd_train(args: argparse.Namespace) -> int:
    from mtgnav.training import train_from_args

    result = train_from_args(
        str(args.config) if args.config else None, args.variant, args.overrides, args.resume
    )
    if os.environ.get("RANK", "0") == "0":  # under torchrun, one summary (rank 0's), not one each
        print(result.summary())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    q = sub.add_parser(
        "train",
        help=f"train a generator ({', '.join(shipped_names())})",
        description="Train from a YAML TrainConfig and/or a variant preset; key=value "
        "overrides follow (e.g. data=data/default out=runs/mtg lr=1e-3 max_minutes=30 "
        "loss.traversability=5). K, the sensor and the task come from the dataset's manifest.",
    )
    q.add_argument("--config", type=Path, help="YAML TrainConfig (partial files are fine)")
    q.add_argument("--variant", choices=shipped_names(), help="preset")
    q.add_argument("--resume", action="store_true", help="continue the run in out=... ")
    q.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    q.set_defaults(func=cmd_train)
