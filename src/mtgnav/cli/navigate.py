"""``mtgnav navigate [benchmark]``: closed-loop runs in simulated worlds."""

from __future__ import annotations

import argparse
from pathlib import Path

from mtgnav.cli.options import live_option, numbers, pair, pose
from mtgnav.generators import registry


def _navigate_options(q: argparse.ArgumentParser) -> None:
    """The options ``navigate`` and ``navigate benchmark`` share."""
    q.add_argument(
        "--planner",
        action="append",
        metavar="NAME|CHECKPOINT",
        help="shipped name, registered peer (the simulation's own: "
        f"{', '.join(n for n in registry.names() if registry.entry(n).needs - {'frame'})}) or "
        "checkpoint folder (benchmark: repeat it, a row may add +route and +gnss, e.g. "
        f"mtg+route+gnss; default {', '.join(registry.navigation_rows())})",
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
            live=args.live,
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
            overwrite=args.overwrite, live=args.live,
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


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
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
        type=pose,
        metavar="X,Y,YAW",
        help="start pose, map frame [m, m, rad] (with --goal; else a pair is drawn); negative "
        "numbers are fine: --start -5,2,0 or --start=-5,2,0",
    )
    nav.add_argument(
        "--goal", type=pair, metavar="X,Y", help="goal, map frame [m] (e.g. --goal -10,40)"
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
        type=numbers,
        metavar="LAT,LON[,YAW]",
        help="the map origin's latitude, longitude [deg] and the map x axis's yaw from east "
        "[deg, counter-clockwise] (for GeoJSON routes and --goal-latlon)",
    )
    nav.add_argument("--goal-latlon", type=pair, metavar="LAT,LON", help="goal in lat/lon [deg]")
    nav.add_argument(
        "--gnss", action="store_true", help="the robot's pose from GNSS fused with odometry"
    )
    live_option(nav, "the run while it drives")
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
    q.add_argument(
        "--worlds", type=int, help="or: this many fresh procedural campuses (default 10)"
    )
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
