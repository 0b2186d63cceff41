"""One interface for every trajectory generator (learned, classical or oracle) and a registry.

A generator maps an ``Observation`` to ``Generated`` trajectories; the evaluation harness, the
figures and the planner call it the same way and never ask which generator it is. Built-in
generators are named in ``generators.registry`` (a module path and class each, imported on
first use); learned models are loaded from a checkpoint path by
``registry.CHECKPOINT_LOADER``.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from mtgnav.errors import MtgnavError
from mtgnav.generators.registry import CHECKPOINT_LOADER, entry, evaluation_names, names
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.grid import GridFrame

if TYPE_CHECKING:
    from mtgnav.generators.frame import EvalFrame
    from mtgnav.world.grid import SemanticMap


@dataclass
class TraversabilityGrid:
    """A generator's prediction of the ground around the robot (a model's traversability head).

    Attributes:
        logits: (H, W) float32 traversable logit per cell (> 0: traversable).
        sdf: (H, W) float32 predicted signed distance [m] to non-traversable ground.
        frame: the robot-frame grid of both (rows forward x, columns left y).
    """

    logits: np.ndarray
    sdf: np.ndarray
    frame: GridFrame

    def __post_init__(self) -> None:
        for name in ("logits", "sdf"):
            a = np.asarray(getattr(self, name), dtype=np.float32)
            if a.shape != tuple(self.frame.shape) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"traversability {name} must be finite with the grid's shape "
                    f"{tuple(self.frame.shape)}, got {a.shape}"
                )
            setattr(self, name, a)

    @property
    def traversable(self) -> np.ndarray:
        """(H, W) bool: cells predicted traversable."""
        return self.logits > 0


@dataclass
class Generated:
    """Output of a generator for one observation.

    Attributes:
        trajectories: (K, T, 2) float32 waypoints [m], robot frame (x forward, y left), origin
            excluded; T = 16 for the paper's setting.
        confidence: optional (K,) float32, higher = more confident.
        traversability: optional predicted grid of the ground around the robot.
    """

    trajectories: np.ndarray
    confidence: np.ndarray | None = None
    traversability: TraversabilityGrid | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.trajectories, dtype=np.float32)
        if t.ndim != 3 or t.shape[0] < 1 or t.shape[1] < 1 or t.shape[2] != 2:
            raise ValueError(f"trajectories must have shape (K >= 1, T >= 1, 2), got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("trajectories contain NaN or infinite values")
        self.trajectories = t
        if self.confidence is not None:
            c = np.asarray(self.confidence, dtype=np.float32)
            if c.shape != (t.shape[0],) or not np.all(np.isfinite(c)):
                raise ValueError(
                    f"confidence must be finite with shape ({t.shape[0]},), got {c.shape}"
                )
            self.confidence = c


@runtime_checkable
class TrajectoryGenerator(Protocol):
    """Anything with a ``name`` that turns an observation into trajectories."""

    name: str

    def generate(self, obs: Observation) -> Generated: ...


@runtime_checkable
class FrameGenerator(Protocol):
    """A generator that needs the whole evaluation frame (the oracle reads its ground truth)."""

    name: str

    def generate_frame(self, frame: EvalFrame) -> Generated: ...


def generate_for(gen: TrajectoryGenerator | FrameGenerator, frame: EvalFrame) -> Generated:
    """Run ``gen`` on one frame: the frame itself for a FrameGenerator, else its observation."""
    if isinstance(gen, FrameGenerator):
        return gen.generate_frame(frame)
    return gen.generate(frame.observation)


class GeneratorError(MtgnavError, ValueError):
    """A generator name or checkpoint path that cannot be opened."""


def _resolve(target: str):
    """The object ``"module:attribute"`` names (the module imported now)."""
    module, attr = target.split(":")
    return getattr(importlib.import_module(module), attr)


def available_generators() -> list[str]:
    """Names of the registered generators, sorted."""
    return sorted(names())


def make_generator(
    name_or_path: str | os.PathLike,
    *,
    task: TaskSpec | None = None,
    sensor: SensorSpec | None = None,
    world: SemanticMap | None = None,
    **kwargs,
) -> TrajectoryGenerator | FrameGenerator:
    """Build a registered generator by name, or load a checkpoint from an existing path.

    ``task`` and ``sensor`` are the specs of the data the generator will run on (a dataset's,
    a robot's): a classical peer is built for them (None: the spec defaults); a learned model
    is refused with an error naming every differing field when it was trained for others
    (None: not checked). ``world`` is the true map, for a generator that needs it (the
    navigation oracle). Other keyword arguments go to the factory (a built-in's config
    fields) or to the loader.
    """
    key = os.fspath(name_or_path)
    e = entry(key)
    if e is not None:
        if "map" in e.needs:
            if world is None:
                raise GeneratorError(
                    f"generator {key!r} needs the true map of the world: it drives only in "
                    f"simulation (`mtgnav navigate --planner {key}`)"
                )
            kwargs["world"] = world
        return _resolve(e.factory).registered(key, task=task, sensor=sensor, **kwargs)
    if Path(key).exists():
        return _resolve(CHECKPOINT_LOADER)(Path(key), task=task, sensor=sensor, **kwargs)
    raise GeneratorError(
        f"unknown generator {key!r}: registered generators are {available_generators()}; "
        f"no checkpoint exists at {key!r}"
    )


def generator_label(spec: str | os.PathLike) -> tuple[str, str]:
    """(label, name or path) of a command-line generator spec.

    ``name=PATH`` labels a checkpoint explicitly; a bare checkpoint path is labelled by its
    folder (``runs/mtg-big/checkpoints/best`` -> ``mtg-big/best``), so two checkpoints of one
    variant can be evaluated side by side; a registered name is its own label.
    """
    key = os.fspath(spec)
    if entry(key) is not None:
        return key, key
    if "=" in key and not Path(key).exists():
        label, target = key.split("=", 1)
        if not label or not target:
            raise GeneratorError(f"generator {key!r}: expected NAME=PATH or a registered name")
        return label, target
    path = Path(key)
    parts = path.resolve().parts if path.exists() else path.parts
    if len(parts) >= 3 and parts[-2] == "checkpoints":
        return f"{parts[-3]}/{parts[-1]}", key  # <run>/checkpoints/<best|last>
    return (parts[-1] if parts else key), key


def make_labelled_generators(
    specs: list[str], task: TaskSpec | None = None, sensor: SensorSpec | None = None
) -> list[TrajectoryGenerator]:
    """Generators of command-line specs for data of ``task`` and ``sensor`` (see
    ``make_generator``), each named by ``generator_label``; GeneratorError when two get the
    same label (say ``name=PATH`` to tell them apart)."""
    labelled = [generator_label(s) for s in specs]
    labels = [label for label, _ in labelled]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise GeneratorError(
            f"generators {twice} are given more than once; label each, e.g. --generator "
            "mine=runs/a/checkpoints/best --generator theirs=runs/b/checkpoints/best"
        )
    navigation = [t for _, t in labelled if entry(t) is not None and t not in evaluation_names()]
    if navigation:
        raise GeneratorError(
            f"generators {navigation} are told the goal (or the map) of a navigation run, which "
            f"an evaluation frame has not; evaluated by name: {evaluation_names()}"
        )
    gens = []
    for label, target in labelled:
        gen = make_generator(target, task=task, sensor=sensor)
        if entry(target) is None:
            gen.name = label
        gens.append(gen)
    return gens
