"""``mtgnav world generate|show``: generate and preview maps."""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

from mtgnav.world.classes import PROFILES


def cmd_world_generate(args: argparse.Namespace) -> int:
    from mtgnav._io import removed_on_error, writable_file
    from mtgnav.config import ConfigError, from_dict
    from mtgnav.figures import save_map_preview
    from mtgnav.world.campus import CampusConfig, generate_campus
    from mtgnav.world.io import save_semantic_map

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


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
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
    q.add_argument("--profile", choices=list(PROFILES), help="darken what it cannot cross")
    q.set_defaults(func=cmd_world_show)
