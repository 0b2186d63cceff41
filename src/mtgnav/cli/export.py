"""``mtgnav export``: a trained generator as one ONNX file."""

from __future__ import annotations

import argparse
from pathlib import Path

from mtgnav.generators.registry import shipped_names


def cmd_export(args: argparse.Namespace) -> int:
    from mtgnav.models.export import export_checkpoint

    meta = export_checkpoint(args.generator, args.out, name=args.name, overwrite=args.overwrite)
    print(
        f"wrote {args.out}: {meta['name']}, ONNX opset {meta['opset']}, "
        f"{meta['bytes'] / 1e6:.1f} MB, ONNX Runtime matches torch to {meta['parity_max_abs']:.1e}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the command's parser(s) to ``sub``."""
    q = sub.add_parser(
        "export",
        help="export a trained generator to ONNX (opset 18) for ONNX Runtime",
        description=f"Export a shipped generator ({', '.join(shipped_names())}) or a checkpoint "
        "folder "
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
