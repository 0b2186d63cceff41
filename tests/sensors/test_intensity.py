"""Intensities off the trained 0-255 scale: a driver that normalises to 0-1 is rescaled, NaN
intensities are missing, values outside 0-255 are clipped; each with a warning naming the
range found and what was done, up to ``plan --cloud``'s output."""

import numpy as np
import pypcd4
import pytest

from mtgnav import cli
from mtgnav.planning import Planner
from mtgnav.sensors.pointcloud import CloudConfig, cloud_to_scan, trained_intensity
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec()
CFG = CloudConfig()


@pytest.fixture(scope="module")
def sweep():
    """(N, 4) x, y, z, intensity of a wall 6 m ahead, intensities 1..200 varying by point,
    and the cell of each point (ring * columns + column)."""
    obs = box_observation([(6.0, 7.0, -4.0, 4.0, 2.0)])
    ranges = obs.ranges[-1]
    valid = ranges > 0
    xyz = obs.geometry.directions()[valid] * ranges[valid, None]
    inten = 1.0 + np.arange(len(xyz)) % 200
    return np.column_stack([xyz, inten]), np.flatnonzero(valid.ravel())


def _binned(points, cells):
    out = cloud_to_scan(points, SENSOR)
    return out, out.scan.intensity.ravel()[cells]


def _note(out, name):
    notes = [w for w in out.warnings if w.startswith(name + ":")]
    assert len(notes) == 1, out.warnings
    return notes[0]


def test_intensities_on_the_trained_scale_pass_unchanged(sweep):
    points, cells = sweep
    out, inten = _binned(points, cells)
    np.testing.assert_array_equal(inten, points[:, 3])
    assert not any(w.startswith("intensity") for w in out.warnings)


def test_a_normalising_driver_is_rescaled_to_0_255(sweep):
    points, cells = sweep
    scaled = points.copy()
    scaled[:, 3] /= 255.0
    out, inten = _binned(scaled, cells)
    assert _note(out, "intensity_scale") == (
        "intensity_scale: intensities lie in [0.00392, 0.784] (a driver that normalises to "
        "0-1); rescaled by 255 to the trained 0-255 scale"
    )
    np.testing.assert_array_equal(inten, points[:, 3])


def test_whole_numbers_0_and_1_stay_on_the_0_255_scale():
    values, notes = trained_intensity(np.array([0.0, 1.0, 1.0, 0.0]), CFG)
    np.testing.assert_array_equal(values, [0, 1, 1, 0])
    assert notes == []


def test_nan_intensities_are_missing(sweep):
    points, cells = sweep
    holes = points.copy()
    holes[::4, 3] = np.nan
    holes[1::8, 3] = np.inf
    out, inten = _binned(holes, cells)
    n_bad = len(points[::4]) + len(points[1::8])
    assert _note(out, "intensity_nan") == (
        f"intensity_nan: {n_bad} of {len(points)} returns have a NaN or infinite intensity; "
        f"given missing_intensity {CFG.missing_intensity}"
    )
    assert np.all(inten[::4] == CFG.missing_intensity)
    assert np.all(inten[1::8] == CFG.missing_intensity)
    np.testing.assert_array_equal(inten[2::4], points[2::4, 3])  # the others unchanged


def test_huge_or_negative_intensities_are_clipped(sweep):
    points, cells = sweep
    wild = points.copy()
    wild[::3, 3] = -1e9
    wild[1::3, 3] = 65535.0  # 16-bit reflectivity
    out, inten = _binned(wild, cells)
    n_out = len(points[::3]) + len(points[1::3])
    assert _note(out, "intensity_range") == (
        f"intensity_range: intensities span [-1e+09, 6.55e+04], outside the trained 0-255 "
        f"scale; {n_out} of {len(points)} clipped to it"
    )
    assert np.all(inten[::3] == 0) and np.all(inten[1::3] == 255)


def test_the_warning_reaches_the_plan(sweep):
    points, _ = sweep
    scaled = points.copy()
    scaled[:, 3] /= 255.0
    planner = Planner("straight")
    for i, t in enumerate(np.arange(0.0, 1.01, 1 / 3)):
        planner.add_odometry(0.0, 0.0, t)
        planner.add_scan(scaled if i == 3 else points, t)
    plan = planner.plan(goal=(5.0, 0.0))
    assert [w.split(":")[0] for w in plan.warnings] == ["intensity_scale"]


def test_plan_cloud_prints_the_warning(tmp_path, sweep, capsys):
    points, _ = sweep
    pts = points.astype(np.float32)
    pts[:, 3] = np.nan
    path = tmp_path / "nan.pcd"
    pypcd4.PointCloud.from_points(pts, ("x", "y", "z", "intensity"), (np.float32,) * 4).save(path)
    assert cli.main(["plan", "--cloud", str(path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert f"warning: intensity_nan: {len(pts)} of {len(pts)} returns" in out
