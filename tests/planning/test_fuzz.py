"""Fuzz test: random clouds through ``Planner.plan_clouds`` and ``Planner.add_scan`` answer with
a documented error (ObservationError, PointCloudError among them; HistoryError) or a Plan whose
every number is finite.

The clouds (hypothesis, derandomised: the same cases every run) vary in size (0 to 40,000
points, a whole sweep), scale (millimetres, half size, metres), share of NaN and infinite
points, layout (N x 3/4/5 arrays, structured arrays with or without intensity and ring or
channel fields, extra fields, wrong shapes) and dtype (float32/64, ints, strings, objects,
booleans, complex), and intensity scale (0-255, 0-1, NaN, huge). Most start from a real sweep
of a scene, so that many reach the generator; the rest are points anywhere.
"""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtgnav.planning import STATUSES, HistoryError, Plan, Planner, ScanHistory
from mtgnav.sensors.scan import ObservationError
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec()
FUZZ = dict(
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _sweep() -> np.ndarray:
    """(N, 5) x, y, z, intensity, ring of the newest sweep of ground and two boxes."""
    obs = box_observation([(6.0, 7.0, 1.5, 4.0, 2.0), (3.0, 3.5, -3.0, -2.0, 1.0)])
    ranges = obs.ranges[-1]
    valid = ranges > 0
    xyz = obs.geometry.directions()[valid] * ranges[valid, None]
    ring = np.broadcast_to(np.arange(ranges.shape[0])[:, None], ranges.shape)[valid]
    return np.column_stack([xyz, obs.intensity[-1][valid], ring])


SWEEP = _sweep()
LAYOUTS = ("xyz", "xyzi", "xyzir", "struct", "struct_i", "struct_ir", "struct_channel",
           "struct_extra", "flat", "wide", "cube")  # fmt: skip
DTYPES = ("f4", "f8", "i4", "u2", "U8", "O", "?", "c8")


@st.composite
def clouds(draw):
    """A random cloud in one of LAYOUTS, with a random dtype, scale, NaN and inf shares."""
    n = draw(st.sampled_from([0, 5, 100, 3000, len(SWEEP), len(SWEEP)]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.integers(0, 3)) > 0:
        pts = SWEEP[rng.integers(0, len(SWEEP), n)] if n < len(SWEEP) else SWEEP.copy()
    else:
        pts = np.column_stack(
            [
                rng.normal(0, draw(st.sampled_from([1.0, 30.0])), (n, 3)),
                rng.uniform(0, 255, n),
                rng.integers(0, 20, n),
            ]  # fmt: skip
        )
    pts = pts.astype(np.float64)
    pts[:, :3] *= draw(st.sampled_from([1.0, 1.0, 1.0, 0.5, 1000.0]))
    pts[:, 3] *= draw(st.sampled_from([1.0, 1.0, 1 / 255, -1e9, np.nan, 300.0]))
    pts[rng.random(n) < draw(st.sampled_from([0.0, 0.0, 0.0, 0.1, 0.6, 1.0])), :3] = np.nan
    if draw(st.integers(0, 9)) == 0:
        pts[rng.random(n) < 0.01, 2] = np.inf
    layout = draw(st.sampled_from(LAYOUTS))
    dtype = draw(st.sampled_from(DTYPES)) if draw(st.integers(0, 3)) == 0 else "f4"
    return _layout(pts, layout, dtype)


def _layout(pts: np.ndarray, layout: str, dtype: str) -> np.ndarray:
    """``pts`` (N, 5) in a layout and dtype."""
    with np.errstate(invalid="ignore", over="ignore"):
        if layout == "xyz":
            return pts[:, :3].astype(dtype)
        if layout == "xyzi":
            return pts[:, :4].astype(dtype)
        if layout == "xyzir":
            return pts.astype(dtype)
        if layout == "flat":
            return pts[:, 0].astype(dtype)
        if layout == "wide":
            return np.column_stack([pts, pts[:, :1]]).astype(dtype)
        if layout == "cube":
            return pts[:, :3, None].astype(dtype)
        names = {"struct": "xyz", "struct_i": "xyzi", "struct_ir": "xyzir",
                 "struct_channel": "xyzic", "struct_extra": "xyzie"}[layout]  # fmt: skip
        field = {"x": "x", "y": "y", "z": "z", "i": "intensity", "r": "ring", "c": "channel",
                 "e": "elevation"}  # fmt: skip
        kinds = {"r": "u2", "c": "u2"}
        arr = np.zeros(len(pts), dtype=[(field[c], kinds.get(c, dtype)) for c in names])
        for j, c in enumerate(names):
            col = pts[:, min(j, 4)]
            if c in "rc":
                col = np.nan_to_num(col, nan=0.0, posinf=0.0, neginf=0.0)
            arr[field[c]] = col.astype(arr.dtype[field[c]])
        return arr


def check(planner: Planner, make_plan) -> None:
    """``make_plan()`` raises a documented error (one line) or gives a finite Plan."""
    try:
        plan = make_plan()
    except (ObservationError, HistoryError) as e:
        assert "\n" not in str(e) and str(e)
        return
    assert isinstance(plan, Plan) and plan.status in STATUSES
    for a in (plan.trajectories, plan.raw_trajectories, plan.clear_length, plan.path_length):
        assert np.all(np.isfinite(a))
    for a in (plan.confidence, plan.next_waypoint):
        assert a is None or np.all(np.isfinite(a))
    json.dumps(plan.to_json(), allow_nan=False)


@pytest.fixture(scope="module")
def straight():
    return Planner("straight")


@pytest.fixture(scope="module")
def mtg():
    return Planner("mtg")


def test_layouts_reach_the_planner(straight):
    """The fuzz's clouds are not all refused: the clean layouts of a whole sweep plan."""
    for layout in ("xyz", "xyzi", "xyzir", "struct", "struct_i", "struct_ir", "struct_extra"):
        plan = straight.plan_clouds([_layout(SWEEP, layout, "f4")], goal=(10.0, 0.0))
        assert plan.status in STATUSES


@settings(max_examples=250, **FUZZ)
@given(cloud=clouds(), goal=st.tuples(st.floats(-20, 20), st.floats(-20, 20)))
def test_fuzz_straight(straight, cloud, goal):
    check(straight, lambda: straight.plan_clouds([cloud], goal=goal))


@settings(max_examples=60, **FUZZ)
@given(cloud=clouds(), stamp=st.floats(0.0, 1e6))
def test_fuzz_streaming_mtg(mtg, cloud, stamp):
    """Through the streaming history: add_scan may refuse the cloud; plan then answers."""
    mtg.history = ScanHistory(mtg.sensor, mtg.config.history, mtg.config.cloud)

    def stream():
        mtg.add_odometry(0.5, 0.1, stamp - 1.0)
        for i in range(SENSOR.n_scans):
            t = stamp + i * SENSOR.scan_period
            mtg.add_odometry(0.5, 0.1, t)
            mtg.add_scan(cloud, t)
        return mtg.plan(goal=(10.0, 2.0), now=stamp + SENSOR.n_scans * SENSOR.scan_period)

    check(mtg, stream)
