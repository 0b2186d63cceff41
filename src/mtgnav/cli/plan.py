"""``mtgnav plan``: plan from point clouds (PCD files)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mtgnav.cli.options import pair


def cmd_plan(args: argparse.Namespace) -> int:
    from mtgnav.planning.plot import plan_command

    clouds = [c for group in args.cloud for c in group]
    plan, paths = plan_command(
        clouds, args.out, args.generator, args.velocity, args.goal, overwrite=args.overwrite
    )
    clear = int((~plan.blocked).sum())
    print(f"{plan.generator}: {plan.status}, {clear} of {len(plan.blocked)} paths clear")
    for w in plan.warnings:
        print(f"warning: {w}")
    print(f"wrote {paths['json']} and {paths['png']}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    q = sub.add_parser(
        "plan",
        help="plan from point clouds (PCD): checked paths, plan.json and a bird's-eye PNG",
        description="Run a generator on 1 to 3 lidar sweeps (PCD files, oldest first, one scan "
        "period apart; fewer are repeated as if standing still), check every path against the "
        "obstacles the lidar sees and choose the clear path nearest the goal. Writes "
        "plan.json and plan.png into --out.",
    )
    q.add_argument(
        "--cloud",
        action="append",
        nargs="+",
        required=True,
        metavar="PCD",
        help="PCD file(s) in the sensor frame, oldest first",
    )
    q.add_argument(
        "--velocity",
        type=pair,
        default=(0.0, 0.0),
        metavar="V,W",
        help="odometry held over the history: v [m/s], w [rad/s] (default 0,0; negative "
        "numbers are fine: --velocity -0.5,0 or --velocity=-0.5,0)",
    )
    q.add_argument(
        "--goal",
        type=pair,
        default=None,
        metavar="X,Y",
        help="goal [m], robot frame (x, y); a goal behind: --goal -10,0 or --goal=-10,0",
    )
    q.add_argument(
        "--generator",
        default="mtg",
        help="shipped name, registered peer, checkpoint folder or .onnx file (default mtg)",
    )
    q.add_argument("--out", required=True, type=Path, help="output folder")
    q.add_argument("--overwrite", action="store_true", help="replace an earlier plan in --out")
    q.set_defaults(func=cmd_plan)
