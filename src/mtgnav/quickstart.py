"""``mtgnav quickstart``: the README's main command, done in minutes on a laptop CPU.

1. builds a small dataset of procedural worlds that no shipped model was trained on
   (its seed family differs from the default dataset's);
2. loads the shipped weights of mtg, mtg1, dlow and cvae (or, with ``retrain``, trains each
   briefly on the small dataset's train split);
3. evaluates them beside the classical peers and writes ``report.md`` with Table I and figures.
"""

from __future__ import annotations

import logging
from pathlib import Path

from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig
from mtgnav.evaluation.report import evaluate_dataset
from mtgnav.generators import registry
from mtgnav.models.generator import SHIPPED_NAMES, shipped_checkpoint

QUICKSTART_SEED = 1000  # world seeds of the default dataset come from seed 0
PEERS = registry.names("quickstart")

log = logging.getLogger(__name__)


def _shipped_available() -> bool:
    try:
        for name in SHIPPED_NAMES:
            shipped_checkpoint(name)
    except FileNotFoundError:
        return False
    return True


def quickstart(
    out: str | Path = "runs/quickstart",
    worlds: int = 6,
    frames_per_world: int = 60,
    train_minutes: float = 2.0,
    retrain: bool = False,
) -> Path:
    """Run the whole pipeline into ``out``; returns the path of the report. Each stage is
    announced on the ``mtgnav`` logger (``mtgnav quickstart`` prints it); rerunning resumes the
    dataset and the training runs and replaces the evaluation."""
    out = Path(out)
    data = out / "data"
    train_now = retrain or not _shipped_available()
    stages = 3
    total = f"about {2 + (4 * train_minutes if train_now else 0):.0f} minutes on 2 CPU cores"
    log.info("quickstart into %s: %d stages, %s", out, stages, total)
    log.info("[1/%d] dataset: %d procedural worlds x %d frames -> %s", stages, worlds,
             frames_per_world, data)  # fmt: skip
    cfg = DatasetConfig(frames_per_world=frames_per_world, seed=QUICKSTART_SEED)
    build_dataset(cfg, synth_specs(worlds, QUICKSTART_SEED), data)
    if train_now:
        from mtgnav.training import config_for_variant, train

        log.info("[2/%d] training %s, %g min each (no shipped weights or --retrain)", stages,
                 ", ".join(SHIPPED_NAMES), train_minutes)  # fmt: skip
        learned, split = [], "test"
        for name in SHIPPED_NAMES:
            tc = config_for_variant(
                name, data=str(data), out=str(out / "runs" / name), max_minutes=train_minutes
            )
            result = train(tc, resume=(out / "runs" / name / "config.yaml").exists())
            learned.append(f"{name}={result.best or result.last}")
    else:
        log.info("[2/%d] models: the shipped weights of %s", stages, ", ".join(SHIPPED_NAMES))
        learned, split = list(SHIPPED_NAMES), "all"  # no world here was seen in training
    log.info("[3/%d] evaluating %s beside %s on split %r -> %s", stages, ", ".join(SHIPPED_NAMES),
             ", ".join(PEERS), split, out / "eval")  # fmt: skip
    evaluate_dataset(learned + PEERS, data, split, out / "eval", overwrite=True)
    return out / "eval" / "report.md"
