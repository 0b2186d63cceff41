import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.generators import api
from mtgnav.generators.api import (
    FrameGenerator,
    Generated,
    TrajectoryGenerator,
    available_generators,
    make_generator,
)
from mtgnav.spec import TaskSpec


def test_builtins_are_registered_and_configurable(open_obs):
    assert {"geometric", "library", "straight", "random", "oracle"} <= set(available_generators())
    gen = make_generator("straight", task=TaskSpec(k=3, horizon=10.0))
    assert isinstance(gen, TrajectoryGenerator)
    assert gen.generate(open_obs).trajectories.shape == (3, 16, 2)
    assert isinstance(make_generator("oracle"), FrameGenerator)


def test_bad_config_keys_are_named():
    with pytest.raises(ConfigError, match="unknown key"):
        make_generator("library", n_arc=3)


def test_unknown_name_lists_the_registered_ones():
    with pytest.raises(ValueError, match="registered generators are .*geometric.*no checkpoint"):
        make_generator("mtg-nope")


SEEN = []


def _fake_loader(path, **kw):
    SEEN.append((path, kw))
    return "model"


def test_checkpoint_loader_is_tried_after_the_registry(monkeypatch, tmp_path):
    monkeypatch.setattr(api, "CHECKPOINT_LOADER", f"{__name__}:_fake_loader")
    SEEN.clear()
    ckpt = tmp_path / "mtg.safetensors"
    ckpt.write_bytes(b"")
    assert make_generator(ckpt, k=7) == "model"
    assert SEEN == [(ckpt, {"task": None, "sensor": None, "k": 7})]
    with pytest.raises(ValueError, match="no checkpoint exists"):
        make_generator(tmp_path / "missing.safetensors")


def test_generated_validates():
    g = Generated(np.zeros((2, 16, 2)), np.array([1.0, 0.5]))
    assert g.trajectories.dtype == np.float32
    with pytest.raises(ValueError, match="shape"):
        Generated(np.zeros((16, 2)))
    with pytest.raises(ValueError, match="NaN"):
        Generated(np.full((1, 16, 2), np.nan))
    with pytest.raises(ValueError, match="confidence"):
        Generated(np.zeros((2, 16, 2)), np.ones(3))


def test_nested_config_reaches_the_perception(wall_obs):
    # Obstacles only from 2.5 m above the ground: the 2 m wall no longer blocks any arc.
    tall = make_generator("library", perception={"step_height": 2.5, "max_height": 3.0})
    assert tall.cfg.perception.step_height == 2.5
    assert np.all(tall.free_length(wall_obs) == 15.0)
    assert np.all(make_generator("library").free_length(wall_obs) < 15.0)
