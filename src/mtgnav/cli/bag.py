"""``mtgnav bag info|plan``: ROS bags without ROS."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from mtgnav.cli.options import bag_input_options, bag_topics, live_option, pair


def cmd_bag_info(args: argparse.Namespace) -> int:
    from mtgnav.bags import BagReader

    with BagReader(args.bag) as bag:
        print(f"{args.bag}: {bag.format}")
        print(bag.describe())
    return 0


def cmd_bag_plan(args: argparse.Namespace) -> int:
    from mtgnav.planning import Planner
    from mtgnav.planning.replay import ReplayConfig, replay_bag

    cfg = ReplayConfig(
        **bag_topics(args),
        odom_source=args.odom_source,
        path_topic=args.path_topic,
        markers_topic=args.markers_topic,
        copy_clouds=not args.no_clouds,
        goal=args.goal,
        goal_map=args.goal_map,
        format=args.format,
    )
    backend = "onnx" if str(args.generator).endswith(".onnx") else "torch"
    planner = Planner(args.generator, backend=backend)
    with contextlib.ExitStack() as stack:
        live = None
        if args.live is not None:
            from mtgnav.planning.foxglove import BagLiveView

            live = stack.enter_context(BagLiveView(args.live))
            print(f"serving the replay live on ws://127.0.0.1:{live.port}", file=sys.stderr)
        summary = replay_bag(args.bag, args.out, planner, cfg, args.overwrite, live)
    print(f"wrote {summary.line()}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    bag = sub.add_parser("bag", help="ROS bags (ROS 1, ROS 2 sqlite3/MCAP) without ROS")
    bsub = bag.add_subparsers(dest="bag_command", required=True, metavar="SUBCOMMAND")
    q = bsub.add_parser("info", help="topics, message types and counts of a bag")
    q.add_argument("bag", type=Path, help="ROS 1 .bag file or ROS 2 bag folder (or .mcap/.db3)")
    q.set_defaults(func=cmd_bag_info)
    q = bsub.add_parser(
        "plan",
        help="replay a bag through a planner; write the paths as a bag for RViz/Foxglove",
        description="Feed a bag's point clouds and odometry to a planner in recorded order and "
        "write a bag with, per plan, the chosen path (nav_msgs/Path), all K paths "
        "(visualization_msgs/MarkerArray), the plan as JSON (std_msgs/String) and the clouds, "
        "in the lidar's frame and stamps. No ROS install needed.",
    )
    bag_input_options(q)
    q.add_argument(
        "--out", required=True, type=Path, help="bag to write (x.bag: ROS 1; else ROS 2 folder)"
    )
    q.add_argument(
        "--generator",
        default="mtg",
        help="shipped name, registered peer, checkpoint folder or .onnx file (default mtg)",
    )
    q.add_argument(
        "--goal",
        type=pair,
        default=None,
        metavar="X,Y",
        help="goal in the robot frame [m] (default: straight ahead at the horizon); negative "
        "numbers are fine: --goal -10,0 or --goal=-10,0",
    )
    q.add_argument(
        "--goal-map",
        type=pair,
        default=None,
        metavar="X,Y",
        help="goal in the map frame [m]: a Navigator drives to it with the bag's poses "
        "(--pose-topic) and /mtgnav/path is the path it follows",
    )
    q.add_argument(
        "--pose-topic",
        default=None,
        help="with --goal-map: PoseStamped, PoseWithCovarianceStamped, Odometry or tf topic in "
        "the map frame",
    )
    q.add_argument(
        "--format",
        choices=["ros1", "ros2-sqlite3", "ros2-mcap"],
        default=None,
        help="output format (default: ROS 1 for a .bag name; else the input's, ROS 2 MCAP "
        "for a ROS 1 input)",
    )
    q.add_argument(
        "--path-topic", default="/mtgnav/path", help="chosen path topic (default /mtgnav/path)"
    )
    q.add_argument(
        "--markers-topic",
        default="/mtgnav/trajectories",
        help="all K paths topic (default /mtgnav/trajectories)",
    )
    q.add_argument("--no-clouds", action="store_true", help="do not copy the clouds")
    q.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    live_option(q, "each cloud and plan as the replay makes it")
    q.set_defaults(func=cmd_bag_plan)
