"""The robot-side API answers wrongly typed arguments with the project's errors, naming the
argument, what was given and what is expected: ObservationError for sensor data and stamps,
HistoryError for non-finite stamps and readings, PlanningError for a goal; numbers given as
Python ints or NumPy scalars keep working."""

import dataclasses

import numpy as np
import pytest

from mtgnav.errors import MtgnavError
from mtgnav.planning import HistoryConfig, HistoryError, Planner, PlanningError, ScanHistory
from mtgnav.sensors.pointcloud import PointCloudError
from mtgnav.sensors.scan import ObservationError
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec()
BAD_NUMBERS = [("1.0", r"'1.0' \(str\)"), (None, r"None \(NoneType\)"), (True, "True"),
               (np.array([1.0, 2.0]), r"an array of shape \(2,\)")]  # fmt: skip


@pytest.fixture()
def planner():
    return Planner("straight")


@pytest.mark.parametrize(("value", "shown"), BAD_NUMBERS)
def test_odometry_values_must_be_numbers(planner, value, shown):
    with pytest.raises(
        ObservationError, match=rf"odometry v \[m/s\] must be a real number, got {shown}"
    ):  # noqa: E501
        planner.add_odometry(value, 0.0, 1.0)
    with pytest.raises(ObservationError, match=rf"odometry w \[rad/s\] must be .* got {shown}"):
        planner.add_odometry(0.0, value, 1.0)
    with pytest.raises(ObservationError, match=rf"the odometry stamp \[s\] must be .* {shown}"):
        planner.add_odometry(0.0, 0.0, value)
    assert not planner.history._odom  # nothing stored


@pytest.mark.parametrize(("value", "shown"), BAD_NUMBERS)
def test_scan_stamps_must_be_numbers(planner, value, shown):
    cloud = np.array([[5.0, 0.0, -0.5]])
    with pytest.raises(ObservationError, match=rf"the scan stamp \[s\] must be .* got {shown}"):
        planner.add_scan(cloud, value)


def test_non_finite_stamps_and_readings_are_history_errors(planner):
    for stamp in (np.nan, np.inf, -np.inf, np.float32("nan")):
        with pytest.raises(HistoryError, match="out_of_order: the scan stamp must be finite"):
            planner.add_scan(np.zeros((1, 3)), stamp)
        with pytest.raises(HistoryError, match="out_of_order: the odometry stamp must be"):
            planner.add_odometry(0.0, 0.0, stamp)
    with pytest.raises(HistoryError, match="odometry must be finite"):
        planner.add_odometry(np.inf, 0.0, 1.0)
    with pytest.raises(ObservationError, match="now \\[s\\] must be a real number, got 'x'"):
        planner.plan(now="x")
    with pytest.raises(HistoryError, match="now must be finite"):
        planner.plan(now=np.nan)


def test_implausible_odometry_is_refused_on_arrival(planner):
    with pytest.raises(ObservationError, match=r"v=300 m/s, w=0 rad/s lies beyond .* dropped"):
        planner.add_odometry(300.0, 0.0, 1.0)
    assert not planner.history._odom


def test_python_ints_and_numpy_scalars_keep_working(planner, wall_obs):
    h = planner.history
    planner.add_odometry(1, 0, 0)
    planner.add_odometry(np.float32(1.5), np.int64(0), np.float64(0.5))
    planner.add_odometry(np.array(1.0), np.array(0.0), np.array(1.0))  # 0-d arrays
    assert [r[0] for r in h._odom] == [0.0, 0.5, 1.0]
    assert all(type(x) is float for r in h._odom for x in r)
    for goal in [(5, 0), [5, 0], np.array([5, 0], np.int32), np.array([[5.0], [0.0]])]:
        plan = planner.plan(wall_obs, goal=goal)
        np.testing.assert_array_equal(plan.goal, [5.0, 0.0])


@pytest.mark.parametrize(
    ("goal", "shown"),
    [
        ("5,0", r"'5,0' \(str\)"),
        (object(), r"<object object at .*> \(object\)"),
        ((1.0, 2.0, 3.0), "a tuple of 3 item"),
        ([1.0, [2.0, 3.0]], "a list of 2 item"),  # ragged
        (np.array(["5", "0"]), r"an array of shape \(2,\) and dtype <U1"),
        (5.0, r"5.0 \(float\)"),
        ({"x": 5, "y": 0}, r"{'x': 5, 'y': 0} \(dict\)"),
    ],
)
def test_goal_must_be_two_numbers(planner, wall_obs, goal, shown):
    with pytest.raises(PlanningError, match=rf"^goal must be \(x, y\): two numbers .* got {shown}"):
        planner.plan(wall_obs, goal=goal)


def test_goal_must_be_finite(planner, wall_obs):
    with pytest.raises(PlanningError, match="goal must be finite"):
        planner.plan(wall_obs, goal=(np.nan, 0.0))


def test_plan_names_wrong_shaped_velocities(planner, wall_obs):
    obs = dataclasses.replace(wall_obs, velocities=np.zeros((10, 3), np.float32))
    with pytest.raises(ObservationError, match=r"velocities must have shape \(10, 2\)"):
        planner.plan(obs)


@pytest.mark.parametrize(
    ("velocity", "shown"),
    [
        ("a", r"'a' \(str\)"),
        ((1.0, 2.0, 3.0), "a tuple of 3 item"),
        (None, "None"),
        (np.zeros((4, 2)), r"an array of shape \(4, 2\)"),
        ([[1.0, 2.0], [3.0]], "a list of 2 item"),
    ],
)
def test_plan_clouds_velocity_is_checked(planner, wall_pcd, velocity, shown):
    with pytest.raises(
        ObservationError,
        match=rf"velocity must be one \(v, w\) or \(10, 2\) readings .* got {shown}",
    ):  # noqa: E501
        planner.plan_clouds([wall_pcd], velocity=velocity)


def test_plan_clouds_wants_a_list(planner, wall_pcd):
    for clouds in (None, wall_pcd, np.zeros((100, 3))):
        with pytest.raises(ObservationError, match="clouds must be a list of 1 to 3 clouds"):
            planner.plan_clouds(clouds)
    plan = planner.plan_clouds([wall_pcd], velocity=(1, 0))  # ints keep working
    assert plan.status in ("ok", "no_clear_path", "no_goal")


@pytest.mark.parametrize(
    ("cloud", "message"),
    [
        (None, r"got None \(NoneType\)"),
        (object(), r"got <object object .*> \(object\)"),
        ([[1.0, 2.0, 3.0], [1.0]], "a cloud must be an N x 3/4/5 array, got a list of 2 item"),
        (np.zeros((10, 3), dtype="U3"), "a point array must be numeric, got dtype <U3"),
        (np.zeros((10, 3), dtype=complex), "a point array must be numeric, got dtype complex"),
        (np.zeros(10, dtype=[("x", "f4"), ("y", "f4"), ("z", "U2")]), r"field\(s\) z \(<U2\)"),
        (
            np.zeros(10, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "O")]),
            r"field\(s\) intensity \(object\) must hold numbers",
        ),
    ],
)
def test_clouds_of_the_wrong_type_are_point_cloud_errors(planner, cloud, message):
    with pytest.raises(PointCloudError, match=message):
        planner.add_scan(cloud, 1.0)


def test_a_clock_jump_back_clears_the_stream(planner, wall_obs):
    h = ScanHistory(SENSOR, HistoryConfig(clock_jump=2.0))
    for t in (10.0, 10.1, 10.2):
        h.add_odometry(0.0, 0.0, t)
    with pytest.raises(HistoryError, match="out_of_order"):
        h.add_odometry(0.0, 0.0, 8.5)  # 1.7 s back: less than clock_jump, a late reading
    h.add_odometry(0.0, 0.0, 7.0)  # 3.2 s back: the clock went back
    assert [r[0] for r in h._odom] == [7.0]


def test_every_refusal_is_a_mtgnav_error():
    for cls in (HistoryError, ObservationError, PlanningError, PointCloudError):
        assert issubclass(cls, MtgnavError)
