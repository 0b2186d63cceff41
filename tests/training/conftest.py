import pytest
from synthetic_training import GRID, SENSOR, TASK, datasets, tiny_config

from mtgnav.models import make_model
from mtgnav.training.loop import train


@pytest.fixture(scope="session")
def straight_run(tmp_path_factory):
    """A 9-step (3-epoch) run that resume tests compare against."""
    out = tmp_path_factory.mktemp("straight") / "run"
    return train(tiny_config(out, checkpoint_every=2, log_every=3), datasets=datasets())


@pytest.fixture(scope="session")
def straight_constant_run(tmp_path_factory):
    """The straight run at a constant rate, for resumes that lift max_steps (the cosine
    schedule spans max_steps, so lifting it changes the rates of the steps already taken)."""
    out = tmp_path_factory.mktemp("straight-constant") / "run"
    return train(tiny_config(out, lr_schedule="constant"), datasets=datasets())


@pytest.fixture
def tiny_model():
    def build(variant="mtg", **model):
        cfg = tiny_config("unused", variant, model=model)
        return make_model(cfg.model, SENSOR, TASK, GRID), cfg

    return build
