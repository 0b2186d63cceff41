"""The registry is the one list of generator names: unique names, lazy factories, declared needs,
default lists derived from it; importing the planner loads no generator module."""

import subprocess
import sys

import numpy as np
import pytest

from mtgnav.generators import registry
from mtgnav.generators.api import (
    GeneratorError,
    _resolve,
    make_generator,
    make_labelled_generators,
)
from mtgnav.generators.privileged import GroundTruthOracle, Privileged, StraightToGoal
from mtgnav.spec import TaskSpec
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap


def test_every_name_is_used_once_and_names_its_own_class():
    names = registry.names()
    assert len(names) == len(set(names)) == len(registry.ENTRIES)
    for e in registry.ENTRIES:
        cls = _resolve(e.factory)
        assert callable(cls.registered), e.name
        assert set(e.needs) <= set(registry.NEEDS) and set(e.lists) <= set(registry.LISTS)


def test_an_unknown_need_is_refused():
    with pytest.raises(ValueError, match="needs"):
        registry.Entry("x", "m:C", "x", needs=frozenset({"the weather"}))


def test_the_navigation_planners_have_their_own_names_and_declare_their_needs():
    assert registry.entry("map-oracle").needs == {"map", "goal"}
    assert registry.entry("beeline").needs == {"goal"}
    assert registry.entry("oracle").needs == {"frame"}
    assert not registry.entry("straight").needs
    with pytest.raises(GeneratorError, match="needs the true map"):
        make_generator("map-oracle")
    world = SemanticMap(np.full((100, 100), int(Cls.SIDEWALK)), resolution=0.2)
    assert isinstance(make_generator("map-oracle", world=world), GroundTruthOracle)
    line = make_generator("beeline", task=TaskSpec(k=2))
    assert isinstance(line, StraightToGoal) and isinstance(line, Privileged)
    assert not isinstance(make_generator("straight"), Privileged)


def test_evaluation_refuses_the_navigation_planners():
    assert "map-oracle" not in registry.evaluation_names()
    with pytest.raises(GeneratorError, match="told the goal"):
        make_labelled_generators(["straight", "beeline"])


def test_default_lists_come_from_the_registry():
    assert registry.names("table") == [
        "mtg", "mtg1", "dlow", "cvae", "geometric", "library", "straight", "random",
    ]  # fmt: skip
    assert registry.names("navigation") == ["mtg", "geometric", "library", "map-oracle"]
    assert registry.shipped_names() == ("mtg", "mtg1", "dlow", "cvae")
    with pytest.raises(ValueError, match="unknown default list"):
        registry.names("favourites")


def test_the_shipped_names_are_the_training_presets_and_the_shipped_folders():
    from importlib.resources import files

    from mtgnav.models.config import PRESETS

    assert set(PRESETS) == set(registry.shipped_names())
    shipped = files("mtgnav") / "assets" / "checkpoints"
    assert {p.name for p in shipped.iterdir() if p.is_dir()} == set(registry.shipped_names())


def test_importing_the_planner_loads_no_generator_module_and_no_ground_truth():
    code = (
        "import sys, mtgnav.planning\n"
        "print(sorted(m for m in sys.modules if m.startswith(('mtgnav.groundtruth', "
        "'mtgnav.generators.peers', 'mtgnav.generators.privileged', 'mtgnav.models'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
