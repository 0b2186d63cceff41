"""Option types and option groups that several commands share."""

from __future__ import annotations

import argparse
import re
from pathlib import Path


def _dotted_keys(data: dict, prefix: str = "") -> set[str]:
    """Every ``a.b.c`` key path of nested plain data."""
    keys = set()
    for k, v in data.items():
        keys.add(prefix + k)
        if isinstance(v, dict):
            keys |= _dotted_keys(v, f"{prefix}{k}.")
    return keys


def dataset_config(args: argparse.Namespace):
    """The ``DatasetConfig`` of ``--config`` (or the defaults) with ``--seed``,
    ``--frames-per-world``, ``--profile`` and the ``--set`` overrides applied; a mount height
    the user gave (in either) is the one simulated (``pin_mount_height``)."""
    from mtgnav.config import apply_overrides, from_dict, load_yaml, read_yaml, to_dict
    from mtgnav.data.config import DatasetConfig, pin_mount_height

    cfg = load_yaml(DatasetConfig, args.config) if args.config else DatasetConfig()
    data = to_dict(cfg)
    data["seed"] = args.seed
    if args.frames_per_world is not None:
        data["frames_per_world"] = args.frames_per_world
    if getattr(args, "profile", None):
        data["task"]["profile"] = args.profile
    in_file = _dotted_keys(read_yaml(args.config)) if args.config else set()
    given = {item.split("=", 1)[0].strip() for item in args.set or []}
    data = pin_mount_height(apply_overrides(data, args.set or []), given, in_file)
    return from_dict(DatasetConfig, data)


def pair(text: str) -> tuple[float, float]:
    """``"X,Y"`` -> (x, y) as floats (argparse type for --velocity and --goal); a negative
    first number is read too (``--goal -10,0``, see ``join_negative_values``)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}") from None
    return x, y


def numbers(text: str) -> str:
    """A comma list of numbers kept as text for the option's own parser (argparse type for
    --origin, so that a negative latitude is read as its value, see ``join_negative_values``)."""
    return text


def pose(text: str) -> tuple[float, float, float]:
    """``"X,Y,YAW"`` -> (x [m], y [m], yaw [rad]) (argparse type for --start)."""
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'X,Y,YAW', got {text!r}") from None
    return x, y, yaw


def odom_topic(args: argparse.Namespace) -> str | None:
    """``--odom-topic``, checked against ``--odom-source``."""
    from mtgnav.bags import BagError

    if args.odom_source == "lidar" and args.odom_topic is not None:
        raise BagError("--odom-topic and --odom-source lidar exclude each other; give one")
    if args.odom_source == "topic" and args.odom_topic is None:
        raise BagError(
            "--odom-topic is required (a bag without odometry: --odom-source lidar estimates "
            "the velocities from the clouds)"
        )
    return args.odom_topic


def bag_topics(args: argparse.Namespace) -> dict[str, str | None]:
    """The ``bags.Topics`` fields the command line gives (``bag_input_options``, --pose-topic);
    those left out keep the ``Topics`` defaults."""
    given = {"cloud_topic": args.cloud_topic, "pose_topic": args.pose_topic}
    given["base_frame"] = args.base_frame
    topics = {k: v for k, v in given.items() if v is not None}
    topics["odom_topic"] = odom_topic(args)
    if args.map_frame is not None:
        topics["map_frame"] = args.map_frame or None
    return topics


def bag_input_options(q: argparse.ArgumentParser) -> None:
    """The input bag and its sensor topics, shared by ``data from-bag`` and ``bag plan``."""
    q.add_argument("bag", type=Path, help="ROS 1 .bag file or ROS 2 bag folder (or .mcap/.db3)")
    q.add_argument("--cloud-topic", required=True, help="sensor_msgs/PointCloud2 topic")
    q.add_argument(
        "--odom-topic",
        default=None,
        help="nav_msgs/Odometry or TwistStamped topic (not with --odom-source lidar)",
    )
    q.add_argument(
        "--odom-source",
        choices=["topic", "lidar"],
        default="topic",
        help="where the velocities come from: --odom-topic (default), or 'lidar': estimated "
        "from the clouds (scan-to-scan registration) for a bag without odometry, flagged as "
        "estimated in the outputs",
    )
    q.add_argument("--map-frame", help="frame of the poses (default map; '' to skip the check)")
    q.add_argument("--base-frame", help="robot frame, for a tf pose topic (default base_link)")


NUMBER_LIST = re.compile(r"-[0-9.]+(?:[eE][-+]?[0-9]+)?(?:,[-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)+")


def live_option(q: argparse.ArgumentParser, what: str) -> None:
    """``--live [PORT]``: serve ``what`` to Foxglove as it happens (default port 8765)."""
    q.add_argument(
        "--live",
        type=int,
        nargs="?",
        const=8765,  # planning.foxglove.DEFAULT_PORT (not imported: the CLI starts light)
        metavar="PORT",
        help=f"serve {what} live to Foxglove (WebSocket on 127.0.0.1:PORT, default 8765, 0: "
        "any free port; in Foxglove: Open connection)",
    )


def value_options(parser: argparse.ArgumentParser) -> set[str]:
    """The option strings, in ``parser`` and its subcommands, whose values are comma lists of
    numbers (``pair``, ``pose``, ``numbers``)."""
    found = set()
    for action in parser._actions:
        if action.type in (pair, pose, numbers):
            found.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= value_options(sub)
    return found


def join_negative_values(argv: list[str], options: set[str]) -> list[str]:
    """``--goal -10,0`` -> ``--goal=-10,0``: argparse takes a value that starts with ``-`` for
    an option; a comma list of numbers after a comma-list option is its value."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in options and NUMBER_LIST.fullmatch(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out
