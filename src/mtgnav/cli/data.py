"""``mtgnav data synth|build|show|stats|from-bag``: build, inspect and summarise datasets."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mtgnav.cli.options import bag_input_options, bag_topics, dataset_config
from mtgnav.world.classes import PROFILES


def cmd_data_synth(args: argparse.Namespace) -> int:
    from mtgnav.data.builder import build_dataset, synth_specs

    cfg = dataset_config(args)
    specs = synth_specs(args.worlds, args.seed)
    man = build_dataset(
        cfg, specs, args.out, args.workers, executor=args.executor, address=args.address
    )
    c = man["counts"]
    print(f"wrote {args.out}: {c['worlds']} worlds, {c['samples']} samples, {c['scans']} scans")
    return 0


def cmd_data_fresh(args: argparse.Namespace) -> int:
    from mtgnav.data.builder import FRESH_SEEDS, build_dataset, fresh_specs

    args.seed = FRESH_SEEDS[0]  # the manifest's seed; each world has its own (fresh_specs)
    cfg = dataset_config(args)
    man = build_dataset(
        cfg,
        fresh_specs(),
        args.out,
        args.workers,
        extra={"benchmark": "fresh", "seeds": list(FRESH_SEEDS)},
        executor=args.executor,
        address=args.address,
        test_only=True,
    )
    c = man["counts"]
    print(f"wrote {args.out}: {c['worlds']} test-only worlds, {c['samples']} samples")
    return 0


def cmd_data_build(args: argparse.Namespace) -> int:
    from mtgnav.data.areas import area_specs
    from mtgnav.data.builder import build_dataset
    from mtgnav.data.config import fit_to_map
    from mtgnav.world.io import load_map

    kwargs = {"resolution": args.resolution} if args.resolution else {}
    world = load_map(args.map, **kwargs)
    cfg = fit_to_map(dataset_config(args), world.resolution)
    world.require_traversable(cfg.task.profile)
    specs = area_specs(args.map, world, args.areas, args.seed, kwargs, cfg.task)
    man = build_dataset(
        cfg,
        specs,
        args.out,
        args.workers,
        extra={"map": str(args.map)},
        executor=args.executor,
        address=args.address,
    )
    c = man["counts"]
    print(f"wrote {args.out}: {c['worlds']} areas, {c['samples']} samples, {c['scans']} scans")
    return 0


def cmd_data_show(args: argparse.Namespace) -> int:
    from mtgnav.data.show import show_sample

    show_sample(args.dir, args.index, args.out, split=args.split)
    print(f"wrote {args.out}")
    return 0


def cmd_data_stats(args: argparse.Namespace) -> int:
    from mtgnav.data.stats import dataset_stats, format_stats

    st = dataset_stats(args.dir)
    print(json.dumps(st, indent=2) if args.json else format_stats(st))
    return 0


def cmd_data_from_bag(args: argparse.Namespace) -> int:
    from mtgnav.data.from_bag import FromBagConfig, dataset_from_bag

    cfg = FromBagConfig(
        **bag_topics(args),
        odom_source=args.odom_source,
        block_seconds=args.block_seconds,
        gap_seconds=args.gap_seconds,
    )
    kwargs = {"resolution": args.resolution} if args.resolution else {}
    man = dataset_from_bag(args.bag, args.map, args.out, dataset_config(args), cfg, kwargs)
    c = man["counts"]
    sizes = ", ".join(f"{k} {len(v)}" for k, v in man["splits"].items())
    print(f"wrote {args.out}: {c['worlds']} time blocks ({sizes}), {c['samples']} samples")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    data = sub.add_parser("data", help="build, inspect and summarise datasets")
    dsub = data.add_subparsers(dest="data_command", required=True, metavar="SUBCOMMAND")

    def add_build_args(q: argparse.ArgumentParser, seed: bool = True) -> None:
        q.add_argument("--out", required=True, type=Path, help="dataset folder to write")
        if seed:
            q.add_argument("--seed", type=int, default=0, help="seed of the whole dataset")
        q.add_argument(
            "--frames-per-world",
            type=int,
            default=None,
            help="samples per world (default: the config's, 200)",
        )
        q.add_argument("--config", type=Path, help="YAML DatasetConfig (defaults otherwise)")
        q.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override, e.g. sensor.mount_height=0.9",
        )
        q.add_argument(
            "--workers",
            type=int,
            default=None,
            help="processes, or Ray tasks at once (default: all cores, all the cluster's CPUs)",
        )
        q.add_argument(
            "--executor",
            choices=["local", "ray"],
            default="local",
            help="local: a process pool (default); ray: one task per world on a Ray cluster "
            "(pip install 'mtgnav[ray]'; see docs/scale.md)",
        )
        q.add_argument(
            "--address",
            default=None,
            help="with --executor ray: the cluster's HEAD:6379 or 'auto' (default: RAY_ADDRESS, "
            "else a local Ray instance)",
        )
        q.add_argument(
            "--profile",
            choices=list(PROFILES),
            default=None,
            help="robot profile: what is traversable (default: the config's, sidewalk)",
        )

    q = dsub.add_parser(
        "synth",
        help="build a dataset of procedural campuses",
        description="Generate N procedural campus worlds, drive a simulated robot through each, "
        "record VLP-16 scans and odometry and compute ground-truth paths. Resumes when rerun.",
    )
    q.add_argument("--worlds", type=int, default=50, help="number of worlds (default 50)")
    add_build_args(q)
    q.set_defaults(func=cmd_data_synth)

    q = dsub.add_parser(
        "fresh",
        help="build the fresh benchmark (test-only worlds of two seeds nobody tuned on)",
        description="Build the fresh benchmark: 12 procedural campuses from each of the seeds "
        "60913 and 81457, never used in development, every world in the test split "
        "(docs/data.md). Settings as data synth's (--set, --config).",
    )
    add_build_args(q, seed=False)
    q.set_defaults(func=cmd_data_fresh)

    q = dsub.add_parser(
        "build",
        help="build a dataset from your own map",
        description="Load a map (ROS map_server YAML, GND colour PNG or mtgnav YAML), split it "
        "into areas (train and test come from different areas), drive and record as synth does.",
    )
    q.add_argument("--map", required=True, type=Path, help="map file")
    q.add_argument("--resolution", type=float, help="[m/pixel], required for colour PNG maps")
    q.add_argument("--areas", type=int, default=10, help="areas to split the map into (default 10)")
    add_build_args(q)
    q.set_defaults(func=cmd_data_build)

    q = dsub.add_parser("show", help="bird's-eye view of one sample")
    q.add_argument("dir", type=Path, help="dataset folder")
    q.add_argument("--index", type=int, default=0, help="sample index within --split (default 0)")
    q.add_argument("--split", default="all", help="train, val, test or all (default all)")
    q.add_argument("--out", type=Path, required=True, help="PNG file to write")
    q.set_defaults(func=cmd_data_show)

    q = dsub.add_parser("stats", help="samples, paths per sample, share of occluded frames")
    q.add_argument("dir", type=Path, help="dataset folder")
    q.add_argument("--json", action="store_true", help="print JSON")
    q.set_defaults(func=cmd_data_stats)

    q = dsub.add_parser(
        "from-bag",
        help="build a dataset from your robot's bag (clouds, odometry, map-frame pose) + map",
        description="Turn a ROS 1 or ROS 2 (sqlite3, MCAP) bag with point clouds, odometry and "
        "the robot's pose in the map frame, plus a traversability map of the place, into a "
        "dataset with ground truth. Train/val/test are time blocks with gaps between them, "
        "never neighbouring frames.",
    )
    bag_input_options(q)
    q.add_argument(
        "--pose-topic",
        required=True,
        help="PoseStamped, PoseWithCovarianceStamped, Odometry or tf topic in the map frame",
    )
    q.add_argument("--map", required=True, type=Path, help="traversability map of the place")
    q.add_argument("--resolution", type=float, help="[m/pixel], required for colour PNG maps")
    q.add_argument("--block-seconds", type=float, default=60.0, help="length of a time block")
    q.add_argument("--gap-seconds", type=float, default=10.0, help="gap left between blocks")
    q.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    q.add_argument("--seed", type=int, default=0, help="seed of the block-to-split assignment")
    q.add_argument("--config", type=Path, help="YAML DatasetConfig: task, sensor, ground truth")
    q.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override, e.g. sensor.n_rings=32"
    )
    q.add_argument("--profile", choices=list(PROFILES), default=None)
    q.set_defaults(func=cmd_data_from_bag, frames_per_world=None)
