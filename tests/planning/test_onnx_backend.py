"""The shipped ``mtg`` exported to ONNX: ONNX Runtime matches torch to 1e-4 for the same noise
on a street-like observation; the cached export of a shipped model is made once; a process that
plans with ``backend="onnx"`` from point clouds never imports torch (nor ``mtgnav.models``)."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mtgnav.cli import main
from mtgnav.planning import onnx_backend as ob
from mtgnav.sensors.synthetic import box_observation

TOL = 1e-4


@pytest.fixture(scope="module")
def mtg_onnx(tmp_path_factory):
    """The shipped mtg exported through the cache (a child process runs `mtgnav export`)."""
    cache = tmp_path_factory.mktemp("cache")
    old = os.environ.get("MTGNAV_CACHE")
    os.environ["MTGNAV_CACHE"] = str(cache)
    try:
        path = ob.pretrained_onnx("mtg")
        yield path
    finally:
        if old is None:
            os.environ.pop("MTGNAV_CACHE")
        else:
            os.environ["MTGNAV_CACHE"] = old


def test_shipped_mtg_matches_torch_for_the_same_noise(mtg_onnx):
    import torch

    from mtgnav.models import observation_to_batch
    from mtgnav.models.checkpoint import load_model
    from mtgnav.models.generator import shipped_checkpoint

    model, meta = load_model(shipped_checkpoint("mtg"))
    gen = ob.load_onnx_generator(mtg_onnx)
    assert gen.name == "mtg" and gen.info.opset == 18
    assert gen.sensor == meta.sensor and gen.task == meta.task
    wall = [(4.0, 4.6, -6.0, 6.0, 2.0)]  # a wall 4 m ahead, driving and turning
    rng = np.random.default_rng(0)
    for obs in (box_observation(wall, v=1.0, w=0.3), box_observation([], v=0.5)):
        batch = observation_to_batch(obs, model.sensor)
        for noise in (None, *rng.standard_normal((2, *gen.info.noise_shape)).astype(np.float32)):
            got = gen.generate(obs, noise=noise)
            ref = model.generate(batch, noise=None if noise is None else torch.from_numpy(noise))
            np.testing.assert_allclose(got.trajectories, ref.trajectories[0].numpy(), atol=TOL)
            np.testing.assert_allclose(got.confidence, ref.confidence[0].numpy(), atol=TOL)


def test_cached_export_is_reused_and_keyed_by_the_weights(mtg_onnx):
    assert mtg_onnx.parent == ob.cache_dir() and mtg_onnx.name.startswith("mtg-")
    stamp = mtg_onnx.stat().st_mtime_ns
    assert ob.pretrained_onnx("mtg") == mtg_onnx  # no second export
    assert mtg_onnx.stat().st_mtime_ns == stamp
    with pytest.raises(ob.OnnxBackendError, match="no checkpoint for 'nope'"):
        ob.pretrained_onnx("nope")


def test_cli_export_names_a_missing_generator(tmp_path, capsys):
    assert main(["export", "--generator", "no-such-model", "--out", str(tmp_path / "x.onnx")]) == 2
    assert "no-such-model" in capsys.readouterr().err
    assert not (tmp_path / "x.onnx").exists()
    assert main(["export", "--generator", "mtg", "--out", str(tmp_path)]) == 2  # a folder
    assert "is a folder, not a file" in capsys.readouterr().err


def scene_clouds() -> list:
    """Three x, y, z clouds (no intensity, no ring) of a wall 4 m ahead, open on the left."""
    from mtgnav.sensors.scan import Scan

    obs = box_observation([(4.0, 4.6, -6.0, 2.0, 2.0)], v=1.0)
    scans = zip(obs.ranges, obs.intensity, strict=True)
    return [Scan(r, i, obs.geometry).points()[:, :3] for r, i in scans]


def summary(plan) -> dict:
    """The plan's raw (unrounded) fields as JSON-able lists."""
    return {
        "raw_trajectories": plan.raw_trajectories.tolist(),
        "unrefined": None if plan.unrefined is None else plan.unrefined.tolist(),
        "offwalk": None if plan.offwalk is None else plan.offwalk.tolist(),
        "confidence": plan.confidence.tolist(),
        "clear_length": plan.clear_length.tolist(),
        "blocked": plan.blocked.tolist(),
        "status": plan.status,
        "chosen": plan.chosen,
    }


PLAN_ONLY = textwrap.dedent(
    """
    import json, sys
    from mtgnav.planning import Planner
    from test_onnx_backend import scene_clouds, summary
    planner = Planner(sys.argv[1], backend="onnx")
    plan = planner.plan_clouds(scene_clouds(), velocity=(1.0, 0.0), goal=(10.0, 5.0))
    heavy = sorted(m for m in sys.modules if m.split(".")[0] == "torch" or m == "mtgnav.models")
    print(json.dumps({"heavy": heavy, "plan": summary(plan)}))
    """
)


def test_planning_with_the_onnx_backend_never_imports_torch(mtg_onnx):
    """Cloud in, plan out (binning, generation, safety check, choice) in a fresh process: no
    torch there, and the plan is the torch backend's plan."""
    done = subprocess.run(
        [sys.executable, "-c", PLAN_ONLY, str(mtg_onnx)],
        cwd=os.path.dirname(__file__),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["heavy"] == []
    onnx_plan = out["plan"]

    from mtgnav.planning import Planner

    planner = Planner.from_pretrained("mtg")
    torch_plan = summary(planner.plan_clouds(scene_clouds(), velocity=(1.0, 0.0), goal=(10.0, 5.0)))
    head = torch_plan["unrefined"] is not None  # weights with a traversability head refine
    for key in ("unrefined" if head else "raw_trajectories", "confidence"):  # the networks' own
        np.testing.assert_allclose(onnx_plan[key], torch_plan[key], atol=TOL, rtol=0)
    if head:
        # refined on grids that agree to TOL: ten gradient steps keep the paths within a
        # millimetre or so (the bilinear field's gradient changes where a sample crosses a cell)
        np.testing.assert_allclose(
            onnx_plan["raw_trajectories"], torch_plan["raw_trajectories"], atol=0.01, rtol=0
        )
        np.testing.assert_allclose(onnx_plan["offwalk"], torch_plan["offwalk"], atol=0.02, rtol=0)
    else:
        assert onnx_plan["offwalk"] is None and onnx_plan["unrefined"] is None
    for key in ("status", "chosen", "blocked"):
        assert onnx_plan[key] == torch_plan[key], key
    # clear length is measured in steps of 0.05 m along the path: equal up to one step
    np.testing.assert_allclose(onnx_plan["clear_length"], torch_plan["clear_length"], atol=0.051)


def test_from_pretrained_with_the_onnx_backend_runs_the_cached_export(mtg_onnx):
    from mtgnav.planning import Planner

    planner = Planner.from_pretrained("mtg", backend="onnx")
    assert isinstance(planner.generator, ob.OnnxGenerator)
    assert planner.generator.path == mtg_onnx
    plan = planner.plan(box_observation([]), goal=(10.0, 0.0))
    assert plan.status == "ok" and plan.trajectories.shape == (5, 16, 2)
