"""Command-line interface: ``mtgnav <command> ...``; each handler is a thin call into mtgnav."""

from __future__ import annotations

import argparse
import glob
import json
import logging
import os
import re
import sys
from pathlib import Path

from mtgnav import __version__


def _dataset_config(args: argparse.Namespace):
    from mtgnav.config import apply_overrides, from_dict, load_yaml, to_dict
    from mtgnav.data.builder import DatasetConfig

    cfg = load_yaml(DatasetConfig, args.config) if args.config else DatasetConfig()
    data = to_dict(cfg)
    data["seed"] = args.seed
    if args.frames_per_world is not None:
        data["frames_per_world"] = args.frames_per_world
    if getattr(args, "profile", None):
        data["task"]["profile"] = args.profile
    return from_dict(DatasetConfig, apply_overrides(data, args.set or []))


def cmd_data_synth(args: argparse.Namespace) -> int:
    from mtgnav.data.builder import build_dataset, synth_specs

    cfg = _dataset_config(args)
    specs = synth_specs(args.worlds, args.seed)
    man = build_dataset(
        cfg, specs, args.out, args.workers, executor=args.executor, address=args.address
    )
    c = man["counts"]
    print(f"wrote {args.out}: {c['worlds']} worlds, {c['samples']} samples, {c['scans']} scans")
    return 0


def cmd_data_build(args: argparse.Namespace) -> int:
    from mtgnav.data.builder import area_specs, build_dataset, fit_to_map
    from mtgnav.world.io import load_map

    kwargs = {"resolution": args.resolution} if args.resolution else {}
    world = load_map(args.map, **kwargs)
    cfg = fit_to_map(_dataset_config(args), world.resolution)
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


def cmd_world_generate(args: argparse.Namespace) -> int:
    from mtgnav._io import removed_on_error, writable_file
    from mtgnav.config import ConfigError, from_dict
    from mtgnav.figures import save_map_preview
    from mtgnav.world.io import save_semantic_map
    from mtgnav.world.procedural import CampusConfig, generate_campus

    try:
        cfg = from_dict(CampusConfig, {"size_m": [args.size, args.size]})
    except ConfigError as e:
        raise ConfigError(f"--size {args.size:g}: {e}") from e
    writable_file(args.out)
    m = generate_campus(cfg, args.seed)
    preview = args.out.with_suffix(".preview.png")
    names = [args.out.name, args.out.with_suffix(".png").name, preview.name]
    with removed_on_error(args.out.parent, [glob.escape(n) for n in names]):
        save_semantic_map(m, args.out)
        save_map_preview(m, preview)
    print(f"wrote {args.out} ({m.shape[1]} x {m.shape[0]} cells at {m.resolution} m), {preview}")
    return 0


def cmd_world_show(args: argparse.Namespace) -> int:
    from mtgnav._io import writable_file
    from mtgnav.figures import save_map_preview
    from mtgnav.world.io import load_map

    kwargs = {"resolution": args.resolution} if args.resolution else {}
    m = load_map(args.map, **kwargs)
    writable_file(args.out)
    shares = save_map_preview(m, args.out, profile=args.profile)
    top = ", ".join(f"{k} {v:.0%}" for k, v in sorted(shares.items(), key=lambda kv: -kv[1]))
    print(f"wrote {args.out}: {m.name}, {m.shape[1]} x {m.shape[0]} cells; {top}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from mtgnav.training import train_from_args

    result = train_from_args(
        str(args.config) if args.config else None, args.variant, args.overrides, args.resume
    )
    if os.environ.get("RANK", "0") == "0":  # under torchrun, one summary (rank 0's), not one each
        print(result.summary())
    return 0


DEFAULT_GENERATORS = ["mtg", "mtg1", "dlow", "cvae", "geometric", "library", "straight", "random"]


def cmd_eval(args: argparse.Namespace) -> int:
    from mtgnav.evaluation.harness import markdown_table
    from mtgnav.evaluation.report import evaluate_dataset

    summary = evaluate_dataset(
        args.generator or DEFAULT_GENERATORS,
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


def cmd_export(args: argparse.Namespace) -> int:
    from mtgnav.models.export import export_checkpoint

    meta = export_checkpoint(args.generator, args.out, name=args.name, overwrite=args.overwrite)
    print(
        f"wrote {args.out}: {meta['name']}, ONNX opset {meta['opset']}, "
        f"{meta['bytes'] / 1e6:.1f} MB, ONNX Runtime matches torch to {meta['parity_max_abs']:.1e}"
    )
    return 0


def _pair(text: str) -> tuple[float, float]:
    """``"X,Y"`` -> (x, y) as floats (argparse type for --velocity and --goal); a negative
    first number is read too (``--goal -10,0``, see ``_join_negative_values``)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}") from None
    return x, y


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


def _numbers(text: str) -> str:
    """A comma list of numbers kept as text for the option's own parser (argparse type for
    --origin, so that a negative latitude is read as its value, see ``_join_negative_values``)."""
    return text


def _pose(text: str) -> tuple[float, float, float]:
    """``"X,Y,YAW"`` -> (x [m], y [m], yaw [rad]) (argparse type for --start)."""
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'X,Y,YAW', got {text!r}") from None
    return x, y, yaw


def _navigate_options(q: argparse.ArgumentParser) -> None:
    """The options ``navigate`` and ``navigate benchmark`` share."""
    q.add_argument(
        "--planner",
        action="append",
        metavar="NAME|CHECKPOINT",
        help="shipped name, registered peer, checkpoint folder, 'oracle' or 'straight' "
        "(benchmark: repeat it, a row may add +route and +gnss, e.g. mtg+route+gnss; default "
        "mtg, mtg1, geometric, library, oracle)",
    )
    q.add_argument("--replan-hz", type=float, default=None, help="replanning rate (default 1)")
    q.add_argument("--config", type=Path, help="YAML of the loop's (benchmark's) settings")
    q.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting")


def cmd_navigate(args: argparse.Namespace) -> int:
    from mtgnav.navigation.commands import navigate_command
    from mtgnav.navigation.world import NavigationError

    if args.planner is None or len(args.planner) != 1:
        raise NavigationError("navigate needs one --planner (or: benchmark)")
    if args.pair is not None:
        if args.world is not None or args.start is not None or args.goal is not None:
            raise NavigationError(
                "--pair replays a benchmark pair: give --worlds N or --data DIR (with the "
                "benchmark's --seed and --pairs), not --world, --start or --goal"
            )
        if args.route not in (None, "degraded") or args.goal_latlon is not None:
            raise NavigationError(
                "--pair replays a benchmark row: --route degraded (or PLANNER+route) and "
                "--gnss only; no route file or --goal-latlon"
            )
        from mtgnav.navigation.commands import replay_pair_command

        row = args.planner[0] + ("+route" if args.route else "") + ("+gnss" if args.gnss else "")
        result = replay_pair_command(
            args.pair, row, args.out, args.worlds, args.pairs, args.seed, args.data,
            args.config, args.set, args.replan_hz, quick=args.quick, overwrite=args.overwrite,
        )  # fmt: skip
    else:
        if args.world is None:
            raise NavigationError("navigate needs --world SEED|MAP (or --pair N, or: benchmark)")
        if args.worlds is not None or args.pairs is not None or args.data is not None or args.quick:
            raise NavigationError("--worlds, --pairs and --data go with --pair N (or benchmark)")
        result = navigate_command(
            args.world, args.planner[0], args.out, args.start, args.goal, args.replan_hz,
            0 if args.seed is None else args.seed, args.config, args.set, route=args.route,
            origin=args.origin, goal_latlon=args.goal_latlon, gnss=args.gnss,
            overwrite=args.overwrite,
        )  # fmt: skip
    r = result["run"]
    print(
        f"{r['planner']}: {r['outcome']} after {r['time_s']:.1f} s, {r['distance_m']:.1f} m driven "
        f"(shortest {r['shortest_m']:.1f} m), {r['nt_m']:.1f} m on non-traversable ground, "
        f"{r['final_distance_m']:.1f} m from the goal; {r['n_plans']} plans"
    )
    if args.out is not None:
        print(f"wrote {args.out}/run.json, run.gif, run.mcap")
    return 0


def cmd_navigate_benchmark(args: argparse.Namespace) -> int:
    from mtgnav.navigation.benchmark import markdown_table
    from mtgnav.navigation.commands import benchmark_command

    result = benchmark_command(
        args.planner, args.out, args.data, args.worlds, args.pairs, args.quick, args.seed,
        args.workers, args.replan_hz, args.config, args.set, args.gif_planner, not args.no_gif,
        route=args.route, gnss=args.gnss, overwrite=args.overwrite,
    )  # fmt: skip
    print(markdown_table(result["summary"]))
    print(f"wrote {args.out}/results.json, runs.csv, table.md")
    return 0


def _odom_topic(args: argparse.Namespace) -> str | None:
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
        cloud_topic=args.cloud_topic,
        odom_topic=_odom_topic(args),
        odom_source=args.odom_source,
        path_topic=args.path_topic,
        markers_topic=args.markers_topic,
        copy_clouds=not args.no_clouds,
        goal=args.goal,
        goal_map=args.goal_map,
        pose_topic=args.pose_topic,
        map_frame=args.map_frame or None,
        base_frame=args.base_frame,
        format=args.format,
    )
    backend = "onnx" if str(args.generator).endswith(".onnx") else "torch"
    planner = Planner(args.generator, backend=backend)
    summary = replay_bag(args.bag, args.out, planner, cfg, overwrite=args.overwrite)
    print(f"wrote {summary.line()}")
    return 0


def cmd_data_from_bag(args: argparse.Namespace) -> int:
    from mtgnav.data.from_bag import FromBagConfig, dataset_from_bag

    cfg = FromBagConfig(
        cloud_topic=args.cloud_topic,
        odom_topic=_odom_topic(args),
        odom_source=args.odom_source,
        pose_topic=args.pose_topic,
        map_frame=args.map_frame or None,
        base_frame=args.base_frame,
        block_seconds=args.block_seconds,
        gap_seconds=args.gap_seconds,
    )
    kwargs = {"resolution": args.resolution} if args.resolution else {}
    man = dataset_from_bag(args.bag, args.map, args.out, _dataset_config(args), cfg, kwargs)
    c = man["counts"]
    sizes = ", ".join(f"{k} {len(v)}" for k, v in man["splits"].items())
    print(f"wrote {args.out}: {c['worlds']} time blocks ({sizes}), {c['samples']} samples")
    return 0


def _bag_input_options(q: argparse.ArgumentParser) -> None:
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mtgnav",
        description="Learned, mapless trajectory generation (MTG) for outdoor robots: worlds, "
        "simulated sensing, ground truth, datasets, models, evaluation and planning.",
    )
    p.add_argument("--version", action="version", version=f"mtgnav {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    data = sub.add_parser("data", help="build, inspect and summarise datasets")
    dsub = data.add_subparsers(dest="data_command", required=True, metavar="SUBCOMMAND")

    def add_build_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--out", required=True, type=Path, help="dataset folder to write")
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
            choices=["sidewalk", "offroad", "legged"],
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
    _bag_input_options(q)
    q.add_argument(
        "--pose-topic",
        required=True,
        help="PoseStamped, PoseWithCovarianceStamped, Odometry or tf topic in the map frame",
    )
    q.add_argument("--map", required=True, type=Path, help="traversability map of the place")
    q.add_argument("--resolution", type=float, help="[m/pixel], required for colour PNG maps")
    q.add_argument("--map-frame", default="map", help="frame of the poses ('' to skip the check)")
    q.add_argument("--base-frame", default="base_link", help="robot frame (for a tf pose topic)")
    q.add_argument("--block-seconds", type=float, default=60.0, help="length of a time block")
    q.add_argument("--gap-seconds", type=float, default=10.0, help="gap left between blocks")
    q.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    q.add_argument("--seed", type=int, default=0, help="seed of the block-to-split assignment")
    q.add_argument("--config", type=Path, help="YAML DatasetConfig: task, sensor, ground truth")
    q.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override, e.g. sensor.n_rings=32"
    )
    q.add_argument("--profile", choices=["sidewalk", "offroad", "legged"], default=None)
    q.set_defaults(func=cmd_data_from_bag, frames_per_world=None)

    q = sub.add_parser(
        "train",
        help="train a generator (mtg, mtg1, dlow, cvae)",
        description="Train from a YAML TrainConfig and/or a variant preset; key=value "
        "overrides follow (e.g. data=data/default out=runs/mtg lr=1e-3 max_minutes=30 "
        "loss.traversability=5). K, the sensor and the task come from the dataset's manifest.",
    )
    q.add_argument("--config", type=Path, help="YAML TrainConfig (partial files are fine)")
    q.add_argument("--variant", choices=["mtg", "mtg1", "dlow", "cvae"], help="preset")
    q.add_argument("--resume", action="store_true", help="continue the run in out=... ")
    q.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    q.set_defaults(func=cmd_train)

    q = sub.add_parser(
        "eval",
        help="evaluate generators on a dataset split: Table I, figures, report",
        description="Run generators (registry names: mtg, mtg1, dlow, cvae use the shipped "
        "weights; geometric, library, straight, random, oracle; or checkpoint folders) on a "
        "split and write results.json, per_frame.csv, table.md, figures and report.md.",
    )
    q.add_argument(
        "--generator",
        action="append",
        help="name, checkpoint folder or LABEL=checkpoint (repeatable); checkpoints are "
        "labelled by their run folder (default: mtg, mtg1, dlow, cvae, geometric, library, "
        "straight, random)",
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

    q = sub.add_parser(
        "export",
        help="export a trained generator to ONNX (opset 18) for ONNX Runtime",
        description="Export a shipped generator (mtg, mtg1, dlow, cvae) or a checkpoint folder "
        "to one ONNX file (opset 18; preprocessing and the GRU decoder inside the graph; the "
        "sampling noise an input; specs and lidar geometry as JSON metadata 'mtgnav'). The file "
        "is written only if ONNX Runtime reproduces torch to 1e-4; Planner(..., backend='onnx') "
        "runs it without torch.",
    )
    q.add_argument("--generator", required=True, help="shipped name or checkpoint folder")
    q.add_argument("--out", required=True, type=Path, help="ONNX file to write, e.g. mtg.onnx")
    q.add_argument("--name", default=None, help="name stored in the file (default: generator)")
    q.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    q.set_defaults(func=cmd_export)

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
        type=_pair,
        default=(0.0, 0.0),
        metavar="V,W",
        help="odometry held over the history: v [m/s], w [rad/s] (default 0,0; negative "
        "numbers are fine: --velocity -0.5,0 or --velocity=-0.5,0)",
    )
    q.add_argument(
        "--goal",
        type=_pair,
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
    _bag_input_options(q)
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
        type=_pair,
        default=None,
        metavar="X,Y",
        help="goal in the robot frame [m] (default: straight ahead at the horizon); negative "
        "numbers are fine: --goal -10,0 or --goal=-10,0",
    )
    q.add_argument(
        "--goal-map",
        type=_pair,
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
    q.add_argument("--map-frame", default="map", help="frame of the poses ('' to skip the check)")
    q.add_argument("--base-frame", default="base_link", help="robot frame (for a tf pose topic)")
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
    q.set_defaults(func=cmd_bag_plan)

    nav = sub.add_parser(
        "navigate",
        help="drive a simulated robot to a goal with a planner (closed loop); or a benchmark",
        description="A simulated robot (unicycle with speed, acceleration and turn limits, a "
        "lidar and noisy odometry at their rates, moving pedestrians) drives to a goal given "
        "in the map frame, knowing its own pose but never the map: a planner (any generator) "
        "replans at --replan-hz and pure pursuit follows the chosen path, until the goal is "
        "within 2 m, a collision, too much non-traversable ground, a dead end or the time "
        "limit. With --out: run.json, run.gif and run.mcap (Foxglove schemas).",
    )
    nav.add_argument(
        "--world", help="procedural campus seed (a non-negative integer) or a map file"
    )
    nav.add_argument(
        "--start",
        type=_pose,
        metavar="X,Y,YAW",
        help="start pose, map frame [m, m, rad] (with --goal; else a pair is drawn); negative "
        "numbers are fine: --start -5,2,0 or --start=-5,2,0",
    )
    nav.add_argument(
        "--goal", type=_pair, metavar="X,Y", help="goal, map frame [m] (e.g. --goal -10,40)"
    )
    nav.add_argument(
        "--seed",
        type=int,
        default=None,
        help="scene, pedestrians, noise (and the pair if drawn; default 0); with --pair: the "
        "benchmark's seed (default 1)",
    )
    nav.add_argument(
        "--pair", type=int, help="replay pair N of the benchmark (--worlds/--data, --pairs, --seed)"
    )
    nav.add_argument("--worlds", type=int, help="with --pair: the benchmark's --worlds")
    nav.add_argument("--pairs", type=int, help="with --pair: the benchmark's --pairs")
    nav.add_argument("--data", type=Path, help="with --pair: the benchmark's --data")
    nav.add_argument("--quick", action="store_true", help="with --pair: the benchmark's --quick")
    nav.add_argument("--out", type=Path, help="output folder (run.json, run.gif, run.mcap)")
    nav.add_argument(
        "--overwrite", action="store_true", help="replace an earlier run's files in --out"
    )
    nav.add_argument(
        "--route",
        metavar="FILE|degraded",
        help="a coarse route to follow: GeoJSON LineString in lon/lat (with --origin) or CSV of "
        "map-frame x,y (without --start/--goal: drive it from its first point to its last); "
        "'degraded': the benchmark's degraded walkway route for the pair",
    )
    nav.add_argument(
        "--origin",
        type=_numbers,
        metavar="LAT,LON[,YAW]",
        help="the map origin's latitude, longitude [deg] and the map x axis's yaw from east "
        "[deg, counter-clockwise] (for GeoJSON routes and --goal-latlon)",
    )
    nav.add_argument("--goal-latlon", type=_pair, metavar="LAT,LON", help="goal in lat/lon [deg]")
    nav.add_argument(
        "--gnss", action="store_true", help="the robot's pose from GNSS fused with odometry"
    )
    _navigate_options(nav)
    nav.set_defaults(func=cmd_navigate)
    nsub = nav.add_subparsers(dest="navigate_command", metavar="SUBCOMMAND")
    q = nsub.add_parser(
        "benchmark",
        help="every planner on the same start/goal pairs in held-out worlds",
        description="Start/goal pairs 50-300 m apart (straight line), reachable on traversable "
        "ground, in a dataset's test worlds (--data) or fresh campuses (--worlds); every "
        "planner drives every pair with the same pedestrians, without and with a degraded "
        "walkway route (--route), and one row on GNSS (--gnss). Writes results.json, runs.csv, "
        "table.md (success with Wilson 95% intervals, events per km) and, for one row, the "
        "GIF and MCAP of a representative success and failure.",
    )
    q.add_argument("--data", type=Path, help="dataset folder: navigate its test worlds")
    q.add_argument("--worlds", type=int, help="or: this many fresh procedural campuses (default 8)")
    q.add_argument("--pairs", type=int, help="start/goal pairs in all (default 50)")
    q.add_argument(
        "--quick",
        action="store_true",
        help="a small benchmark: one 80 m campus, 1-degree lidar (a learned planner's own lidar "
        "when one is asked for)",
    )
    q.add_argument("--seed", type=int, default=None, help="benchmark seed (default 1)")
    q.add_argument("--workers", type=int, default=1, help="processes (pairs in parallel)")
    q.add_argument(
        "--gif-planner", default=None, help="planner whose success and failure are recorded"
    )
    q.add_argument("--no-gif", action="store_true", help="record no GIF or MCAP")
    q.add_argument(
        "--route",
        choices=["degraded", "none"],
        default=None,
        help="'degraded': every planner also with the degraded walkway route (default none: "
        "the default rows carry their own, mtg+route)",
    )
    q.add_argument(
        "--gnss",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a row of the first planner (with the route) on GNSS fused with odometry "
        "(default off)",
    )
    q.add_argument("--out", required=True, type=Path, help="output folder")
    q.add_argument(
        "--overwrite", action="store_true", help="replace an earlier benchmark's files in --out"
    )
    _navigate_options(q)
    q.set_defaults(func=cmd_navigate_benchmark)

    world = sub.add_parser("world", help="generate and preview maps")
    wsub = world.add_subparsers(dest="world_command", required=True, metavar="SUBCOMMAND")
    q = wsub.add_parser("generate", help="write a procedural campus map (mtgnav YAML + PNG)")
    q.add_argument("--seed", type=int, default=0, help="campus seed (default 0)")
    q.add_argument("--size", type=float, default=200.0, help="side length [m] (default 200)")
    q.add_argument(
        "--out", type=Path, required=True, help="YAML file to write (+ PNG, + .preview.png)"
    )
    q.set_defaults(func=cmd_world_generate)
    q = wsub.add_parser(
        "show",
        help="colour preview of any map with a legend and a class histogram",
        description="Load a map (mtgnav YAML, ROS map_server YAML, colour PNG with or without "
        "its YAML) and write a colour PNG with a legend and the share of each class.",
    )
    q.add_argument("map", type=Path, help="map file")
    q.add_argument("--out", type=Path, required=True, help="PNG file to write")
    q.add_argument("--resolution", type=float, help="[m/pixel], for a colour PNG without YAML")
    q.add_argument(
        "--profile", choices=["sidewalk", "offroad", "legged"], help="darken what it cannot cross"
    )
    q.set_defaults(func=cmd_world_show)
    return p


class _StderrHandler(logging.Handler):
    """Log records as ``mtgnav: [warning: ]message`` on the current ``sys.stderr``."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            level = "" if record.levelno < logging.WARNING else f"{record.levelname.lower()}: "
            print(f"mtgnav: {level}{record.getMessage()}", file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


def configure_logging(level: int = logging.INFO) -> None:
    """Show the package's info lines (per-epoch validation, stages) and warnings on stderr."""
    logger = logging.getLogger("mtgnav")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler())
    logger.setLevel(level)


_NUMBER_LIST = re.compile(r"-[0-9.]+(?:[eE][-+]?[0-9]+)?(?:,[-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)+")


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """The option strings, in ``parser`` and its subcommands, whose values are comma lists of
    numbers (``_pair``, ``_pose``, ``_numbers``)."""
    found = set()
    for action in parser._actions:
        if action.type in (_pair, _pose, _numbers):
            found.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= _value_options(sub)
    return found


def _join_negative_values(argv: list[str], options: set[str]) -> list[str]:
    """``--goal -10,0`` -> ``--goal=-10,0``: argparse takes a value that starts with ``-`` for
    an option; a comma list of numbers after a comma-list option is its value."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in options and _NUMBER_LIST.fullmatch(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run one command. A user error (``MtgnavError``, or an OSError such as a full disk or an
    unwritable path) prints one line ``mtgnav: error: ...`` and returns 2; anything else is a
    bug and keeps its traceback."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(_join_negative_values(argv, _value_options(parser)))
    from mtgnav.errors import MtgnavError, user_message

    configure_logging()
    try:
        return args.func(args)
    except BrokenPipeError:  # `mtgnav ... | head`: the reader left early; not the user's error
        try:  # no second BrokenPipeError when Python flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 1
    except (MtgnavError, OSError) as e:
        _close_progress_bars()  # so that the error starts a line of its own
        print(f"mtgnav: error: {user_message(e)}", file=sys.stderr)
        return 2


def _close_progress_bars() -> None:
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


if __name__ == "__main__":
    sys.exit(main())
