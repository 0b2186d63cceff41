"""The shipped weights give the stored trajectories on three fixed frames (the real XT16 room
scan, a simulated street, a simulated campus sidewalk), to 1e-4, through torch and through
their ONNX export, with each model's fixed noise.

The goldens follow the weights: after retraining a shipped variant, regenerate them from the
repository root with ``python -m tests.models.regen_goldens`` (``--frames`` also rebuilds the
input frames) and commit ``tests/models/data/golden_*.npz``. Exporting takes tens of seconds a
model, so the default run exports ``mtg`` and ``-m slow`` the other three.
"""

import numpy as np
import pytest
from regen_goldens import FRAME_NAMES, golden_path, load_frames, torch_outputs

from mtgnav.models.checkpoint import read_model_meta
from mtgnav.models.export import export_checkpoint
from mtgnav.models.generator import SHIPPED_NAMES, shipped_checkpoint
from mtgnav.planning.onnx_backend import load_onnx_generator

TOL = 1e-4  # [m] for trajectories, [-] for confidences
FRAMES = load_frames()


def golden(variant: str) -> dict[str, np.ndarray]:
    stored = dict(np.load(golden_path(variant), allow_pickle=False))
    signature = read_model_meta(shipped_checkpoint(variant)).model_signature
    assert str(stored.pop("model_signature")) == signature, (
        f"the shipped {variant!r} weights changed since its golden was written: "
        "run `python -m tests.models.regen_goldens` and commit tests/models/data/"
    )
    return stored


def test_frames_are_three_distinct_scenes():
    assert sorted(FRAMES) == sorted(FRAME_NAMES)
    for obs in FRAMES.values():
        assert obs.ranges.shape == (3, 16, 1800) and obs.velocities.shape == (10, 2)
        assert 0.5 < (obs.ranges > 0).mean() < 1.0  # real returns, some beams without
    # the room is small, the street and the campus reach far
    assert FRAMES["xt16"].ranges.max() < 15.0 < FRAMES["street"].ranges.max()


@pytest.mark.parametrize("variant", SHIPPED_NAMES)
def test_torch_gives_the_golden(variant):
    want = golden(variant)
    for name in FRAME_NAMES:
        trajectories, confidence = torch_outputs(variant, FRAMES[name])
        assert trajectories.shape == want[f"{name}/trajectories"].shape
        np.testing.assert_allclose(trajectories, want[f"{name}/trajectories"], atol=TOL, rtol=0)
        np.testing.assert_allclose(confidence, want[f"{name}/confidence"], atol=TOL, rtol=0)


@pytest.mark.parametrize(
    "variant", [v if v == "mtg" else pytest.param(v, marks=pytest.mark.slow) for v in SHIPPED_NAMES]
)
def test_onnx_export_gives_the_golden(variant, tmp_path):
    want = golden(variant)
    export_checkpoint(variant, tmp_path / f"{variant}.onnx")
    gen = load_onnx_generator(tmp_path / f"{variant}.onnx")
    for name in FRAME_NAMES:
        got = gen.generate(FRAMES[name])
        np.testing.assert_allclose(got.trajectories, want[f"{name}/trajectories"], atol=TOL, rtol=0)
        np.testing.assert_allclose(got.confidence, want[f"{name}/confidence"], atol=TOL, rtol=0)


def test_the_golden_is_not_vacuous():
    """The frames give different paths, and the variants differ on one frame."""
    mtg = golden("mtg")
    paths = [mtg[f"{name}/trajectories"] for name in FRAME_NAMES]
    assert all(np.abs(a - b).max() > 0.1 for a in paths for b in paths if a is not b)
    cvae = golden("cvae")["street/trajectories"]
    assert np.abs(cvae - mtg["street/trajectories"]).max() > 0.1
