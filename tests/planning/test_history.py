"""The streaming history: scans and odometry at their own rates, picked by timestamp."""

import numpy as np
import pytest

from mtgnav.planning import HistoryConfig, HistoryError, Planner, ScanHistory
from mtgnav.sensors.scan import Scan
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec()  # 3 scans 1/3 s apart, 10 velocities 0.1 s apart
GEO = SENSOR.geometry()


def marked_scan(value: float) -> Scan:
    """A scan whose every range is ``value``: tells which scan the history picked."""
    ranges = np.full(GEO.shape, value, np.float32)
    return Scan(ranges, np.full(GEO.shape, 10, np.uint8), GEO)


def feed(history, scan_rate=10.0, odom_rate=50.0, until=2.0, v=lambda t: t, w=lambda t: -t):
    """Scans at ``scan_rate`` (ranges = 10 + stamp), odometry at ``odom_rate``, up to ``until``."""
    events = [(t, "scan") for t in np.arange(0.0, until + 1e-9, 1 / scan_rate)]
    events += [(t, "odom") for t in np.arange(0.0, until + 1e-9, 1 / odom_rate)]
    for t, kind in sorted(events):
        if kind == "scan":
            history.add_scan(marked_scan(10.0 + t), t)
        else:
            history.add_odometry(v(t), w(t), t)


def test_picks_scans_one_trained_period_apart_and_interpolates_odometry():
    h = ScanHistory(SENSOR)
    feed(h, scan_rate=10.0, odom_rate=30.0, until=2.0)
    sensed = h.sensed()
    stamps = sensed.observation.ranges[:, 0, 0] - 10.0  # oldest first
    # Slots 2 - 2/3, 2 - 1/3, 2: the nearest 10 Hz scans are 1.3, 1.7, 2.0.
    np.testing.assert_allclose(stamps, [1.3, 1.7, 2.0], atol=1e-5)
    assert sensed.stamp == pytest.approx(2.0)
    # v = t, w = -t sampled at 2 - 0.9 ... 2.0 (linear in t, so interpolation is exact).
    times = 2.0 - 0.1 * np.arange(9, -1, -1)
    np.testing.assert_allclose(sensed.observation.velocities[:, 0], times, atol=1e-5)
    np.testing.assert_allclose(sensed.observation.velocities[:, 1], -times, atol=1e-5)


def test_too_short_history():
    h = ScanHistory(SENSOR)
    with pytest.raises(HistoryError, match="no scan yet") as e:
        h.sensed()
    assert e.value.status == "too_short"
    feed(h, until=0.4)  # scans reach back only 0.4 s; the model needs 2/3 s
    assert h.status() == "too_short"
    with pytest.raises(HistoryError, match=r"no scan within"):
        h.sensed()
    h = ScanHistory(SENSOR)
    for t in np.arange(0.0, 1.01, 0.1):
        h.add_scan(marked_scan(10.0 + t), t)
    h.add_odometry(0.0, 0.0, 0.8)  # odometry starts too late for 10 readings back from 1.0 s
    with pytest.raises(HistoryError, match="odometry starts at 0.800") as e:
        h.sensed()
    assert e.value.status == "too_short"


def test_a_missed_scan_leaves_a_gap():
    h = ScanHistory(SENSOR)
    for t in (0.0, 0.333, 1.0):  # the scan near 2/3 s is missing
        h.add_scan(marked_scan(10.0 + t), t)
    for t in np.arange(0.0, 1.01, 0.05):
        h.add_odometry(0.0, 0.0, t)
    assert h.status() == "too_short"


def test_stale_scan_and_stale_odometry():
    h = ScanHistory(SENSOR, HistoryConfig(max_scan_age=0.5))
    feed(h, until=2.0)
    assert h.status() == "ready"
    assert h.status(now=2.4) == "ready"
    with pytest.raises(HistoryError, match="0.600 s old") as e:
        h.sensed(now=2.6)
    assert e.value.status == "stale"
    for t in np.arange(2.02, 2.8, 0.02):  # odometry goes on, the lidar has stopped
        h.add_odometry(0.0, 0.0, t)
    assert h.status() == "stale"
    h = ScanHistory(SENSOR)
    feed(h, until=2.0, odom_rate=50.0)
    h.add_scan(marked_scan(20.0), 2.5)
    h.add_scan(marked_scan(20.0), 2.8)
    h.add_scan(marked_scan(20.0), 3.0)  # odometry stopped at 2.0 s
    with pytest.raises(HistoryError, match="newest odometry") as e:
        h.sensed()
    assert e.value.status == "stale"


def test_out_of_order_stamps_are_refused_on_arrival():
    h = ScanHistory(SENSOR)
    h.add_scan(marked_scan(5.0), 1.0)
    with pytest.raises(HistoryError, match="not after the previous scan's 1.000 s") as e:
        h.add_scan(marked_scan(5.0), 0.9)
    assert e.value.status == "out_of_order"
    h.add_odometry(0.1, 0.0, 1.0)
    with pytest.raises(HistoryError, match="out_of_order"):
        h.add_odometry(0.1, 0.0, 1.0)
    with pytest.raises(HistoryError, match="finite"):
        h.add_odometry(np.nan, 0.0, 2.0)


def test_old_entries_are_dropped():
    h = ScanHistory(SENSOR)
    feed(h, scan_rate=10.0, odom_rate=50.0, until=30.0, v=np.sin, w=np.cos)
    assert len(h._scans) < 30 and len(h._odom) < 200


def test_streaming_point_clouds_through_the_planner():
    planner = Planner("library")
    obs = box_observation([(6.0, 7.0, -4.0, 4.0, 2.0)])
    scan = obs.ranges[-1]
    pts = obs.geometry.directions()[scan > 0] * scan[scan > 0, None]
    with pytest.raises(HistoryError):
        planner.plan(goal=(10.0, 0.0))
    for i, t in enumerate(np.arange(0.0, 1.05, 0.1)):
        planner.add_odometry(0.0, 0.0, t)
        if i % 2 == 0:  # lidar at 5 Hz
            planner.add_scan(pts, t + 0.01)
    plan = planner.plan(goal=(10.0, 0.0))
    assert plan.stamp == pytest.approx(1.01)
    assert plan.blocked.all() and plan.status == "no_clear_path"
    assert any(w.startswith("intensity_missing") for w in plan.warnings)
