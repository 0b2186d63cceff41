"""Command-line interface: ``mtgnav <command> ...``; each handler is a thin call into mtgnav.

One module per command group adds its parser (``register``); ``options`` holds the option
types and option groups they share."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from mtgnav import __version__
from mtgnav.cli import bag, data, evaluate, export, navigate, plan, train, world
from mtgnav.cli.options import join_negative_values, value_options

GROUPS = (data, train, evaluate, export, plan, bag, navigate, world)
"""The command groups, in the order ``mtgnav --help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mtgnav",
        description="Learned, mapless trajectory generation (MTG) for outdoor robots: worlds, "
        "simulated sensing, ground truth, datasets, models, evaluation and planning.",
    )
    p.add_argument("--version", action="version", version=f"mtgnav {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.register(sub)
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


def main(argv: list[str] | None = None) -> int:
    """Run one command. A user error (``MtgnavError``, or an OSError such as a full disk or an
    unwritable path) prints one line ``mtgnav: error: ...`` and returns 2; anything else is a
    bug and keeps its traceback."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(join_negative_values(argv, value_options(parser)))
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
