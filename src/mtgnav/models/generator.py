"""Trained models as trajectory generators: checkpoints by path, shipped weights by name.

``make_generator("mtg")`` (or ``mtg1``, ``cvae``, ``dlow``) opens the weights shipped in
``mtgnav/assets/checkpoints/<name>``; ``make_generator("runs/x/checkpoints/best")`` opens any
checkpoint folder. Given the ``task`` and ``sensor`` of the data it will run on, loading refuses
a checkpoint trained for other specs, naming the differing fields.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from mtgnav.generators.api import Generated, TraversabilityGrid
from mtgnav.generators.registry import shipped_names
from mtgnav.models.checkpoint import load_model
from mtgnav.models.model import MTGModel, observation_to_batch
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec, TaskSpec

SHIPPED = Path(__file__).resolve().parent.parent / "assets" / "checkpoints"
SHIPPED_NAMES = shipped_names()


class LearnedGenerator:
    """A trained ``MTGModel`` behind the generator interface (batch of one, CPU by default);
    ``task`` and ``sensor`` are the model's. A model with a traversability head also returns
    its predicted grid (``Generated.traversability``)."""

    def __init__(self, model: MTGModel, name: str, threads: int | None = None):
        self.model = model.eval()
        self.name = name
        self.threads = threads
        self.task, self.sensor = model.task, model.sensor

    @classmethod
    def registered(
        cls, name: str, task: TaskSpec | None = None, sensor: SensorSpec | None = None, **kw
    ) -> LearnedGenerator:
        """The registry's factory: the weights shipped as ``name`` (see ``load_learned``)."""
        return load_learned(shipped_checkpoint(name), name=name, task=task, sensor=sensor, **kw)

    def generate(self, obs: Observation) -> Generated:
        if self.threads:
            torch.set_num_threads(self.threads)
        out = self.model.generate(observation_to_batch(obs, self.sensor))
        grid = None
        if out.traversability is not None and self.model.head_grid is not None:
            head = out.traversability[0].numpy()
            grid = TraversabilityGrid(head[0], head[1], self.model.head_grid.frame)
        return Generated(
            out.trajectories[0].numpy().astype(np.float32), out.confidence[0].numpy(), grid
        )


def load_learned(
    path: str | Path,
    name: str | None = None,
    threads: int | None = None,
    task: TaskSpec | None = None,
    sensor: SensorSpec | None = None,
) -> LearnedGenerator:
    """Open a checkpoint folder as a generator; with ``task`` / ``sensor`` (those of the data it
    will see), a CheckpointError names every field in which the checkpoint's differ."""
    model, meta = load_model(path)
    meta.require_specs(task, sensor, "the data")
    return LearnedGenerator(model, name or meta.variant, threads)


def shipped_checkpoint(name: str) -> Path:
    """Folder of the weights shipped under ``name``; FileNotFoundError says how to make them."""
    path = SHIPPED / name
    if not (path / "checkpoint.json").exists():
        raise FileNotFoundError(
            f"no shipped weights for {name!r} at {path}; train them with "
            f"`mtgnav train --variant {name} ...` and pass the checkpoint folder instead"
        )
    return path
