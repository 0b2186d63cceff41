"""Point clouds in: arrays, PointCloud2-style structured arrays and PCD files onto a sensor
spec's range image, with the checks a real cloud needs."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pypcd4
import pytest

from mtgnav.sensors.pointcloud import (
    CloudConfig,
    PointCloudError,
    as_points,
    cloud_to_scan,
    estimate_mount_height,
    infer_rings,
    nearest_per_cell,
    read_pcd,
    ring_tolerance,
)
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec()
XT16 = Path(__file__).parents[1] / "data/real_scans/hesai_xt16_1732848128093928016.pcd"
BOXES = [(6.0, 7.0, -4.0, 4.0, 2.0), (3.0, 3.5, 2.0, 3.0, 1.0)]


@pytest.fixture(scope="module")
def sim_scan():
    """A simulated VLP-16 sweep of flat ground and two boxes (ranges, intensity (16, 1800))."""
    obs = box_observation(BOXES)
    return obs.ranges[-1], obs.intensity[-1]


def _points(ranges, intensity):
    """(N, 5) x, y, z, intensity, ring of the returns of a range image on SENSOR's geometry."""
    geo = SENSOR.geometry()
    valid = ranges > 0
    xyz = geo.directions()[valid] * ranges[valid, None]
    ring = np.broadcast_to(np.arange(ranges.shape[0])[:, None], ranges.shape)[valid]
    return np.column_stack([xyz, intensity[valid], ring])


def test_xyz_cloud_recovers_the_range_image(sim_scan):
    ranges, intensity = sim_scan
    out = cloud_to_scan(_points(ranges, intensity)[:, :3], SENSOR)
    assert out.ring_source == "elevation"
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-5, atol=1e-5)
    assert out.n_returns == int((ranges > 0).sum())
    assert not out.has_intensity
    assert np.all(out.scan.intensity[ranges > 0] == CloudConfig().missing_intensity)
    assert np.all(out.scan.intensity[ranges == 0] == 0)
    assert any(w.startswith("intensity_missing") for w in out.warnings)
    assert out.mount_height == pytest.approx(0.6, abs=1e-3)


def test_intensity_and_ring_columns_are_used(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)
    four = cloud_to_scan(pts[:, :4], SENSOR)
    np.testing.assert_array_equal(four.scan.intensity, intensity)
    assert four.has_intensity and not any("intensity" in w for w in four.warnings)
    five = cloud_to_scan(pts, SENSOR)
    assert five.ring_source == "field"
    np.testing.assert_allclose(five.scan.ranges, ranges, rtol=1e-5, atol=1e-5)


def test_pointcloud2_structured_array(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2")]
    cloud = np.zeros(len(pts), dtype)
    for i, name in enumerate(["x", "y", "z", "intensity", "ring"]):
        cloud[name] = pts[:, i]
    out = cloud_to_scan(cloud, SENSOR)
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(out.scan.intensity, intensity)
    with pytest.raises(PointCloudError, match=r"no field\(s\) \['z'\]"):
        as_points(np.zeros(3, [("x", "<f4"), ("y", "<f4")]))


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_files_in_every_encoding(tmp_path, sim_scan, encoding):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)[:, :4].astype(np.float32)
    path = tmp_path / f"scan_{encoding}.pcd"
    pc = pypcd4.PointCloud.from_points(pts, ("x", "y", "z", "intensity"), (np.float32,) * 4)
    pc.save(path, encoding=pypcd4.Encoding(encoding))
    assert read_pcd(path).dtype.names == ("x", "y", "z", "intensity")
    out = cloud_to_scan(path, SENSOR)
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(out.scan.intensity, intensity)


def test_unreadable_pcd_names_the_file(tmp_path):
    bad = tmp_path / "bad.pcd"
    bad.write_text("not a pcd\n")
    with pytest.raises(PointCloudError, match="bad.pcd"):
        cloud_to_scan(bad, SENSOR)
    with pytest.raises(PointCloudError, match="no such PCD file"):
        cloud_to_scan(tmp_path / "missing.pcd", SENSOR)


def test_infer_rings_hand_worked():
    rings = SENSOR.geometry().elevations  # -15 .. 15 deg every 2 deg
    el = np.deg2rad([-15.0, -14.2, -13.3, 14.9, 20.0])
    ring, on = infer_rings(el, rings, np.deg2rad(0.6))
    np.testing.assert_array_equal(ring, [0, 0, 1, 15, 15])
    np.testing.assert_array_equal(on, [True, False, True, True, False])


def test_ring_tolerance_widens_near_the_sensor():
    tol = np.rad2deg(ring_tolerance(np.array([0.5, 100.0]), CloudConfig(beam_offset=0.05)))
    assert tol[0] == pytest.approx(0.4 + np.rad2deg(np.arctan(0.05 / 0.5)))
    assert tol[1] == pytest.approx(0.4, abs=0.03)
    np.testing.assert_allclose(np.rad2deg(ring_tolerance(np.array([0.5]), CloudConfig())), 0.4)


def test_mount_height_estimate_hand_worked():
    # Flat ground 0.9 m below the sensor, every 0.5 m between 1 and 10 m, plus a wall at 5 m.
    d = np.arange(1.0, 10.0, 0.5)
    ground = np.column_stack([d, np.zeros_like(d), np.full_like(d, -0.9)])
    wall = np.column_stack([np.full(5, 5.0), np.zeros(5), np.linspace(-0.8, -0.4, 5)])
    robot = np.array([[0.3, 0.0, -0.5]])  # the robot's own body: within 1 m, ignored
    assert estimate_mount_height(np.concatenate([ground, wall, robot]), min_points=5) == (
        pytest.approx(0.9)
    )
    assert estimate_mount_height(ground[:3], min_points=5) is None


def test_nan_points_are_dropped_but_other_bad_clouds_are_refused(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)[:, :3]
    with_nan = np.concatenate([pts, np.full((100, 3), np.nan)])
    out = cloud_to_scan(with_nan, SENSOR)
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-5, atol=1e-5)
    assert out.n_points == len(with_nan)
    with pytest.raises(PointCloudError, match="NaN"):
        cloud_to_scan(np.full((10, 3), np.nan), SENSOR)
    with pytest.raises(PointCloudError, match="infinite"):
        cloud_to_scan(np.concatenate([pts, [[np.inf, 0, 0]]]), SENSOR)
    with pytest.raises(PointCloudError, match="empty"):
        cloud_to_scan(np.zeros((0, 3)), SENSOR)
    with pytest.raises(PointCloudError, match="all zero"):
        cloud_to_scan(np.zeros((50, 3)), SENSOR)
    with pytest.raises(PointCloudError, match="millimetres"):
        cloud_to_scan(pts * 1000.0, SENSOR)
    with pytest.raises(PointCloudError, match=r"N x 3"):
        cloud_to_scan(np.zeros((10, 2)), SENSOR)


@pytest.mark.parametrize(
    "lo, hi", [(-30.67, 10.67), (-15.5, 15.5)], ids=["hdl32", "32_rings_over_31_deg"]
)
def test_32_ring_cloud_is_refused(lo, hi):
    hdl32 = SensorSpec(n_rings=32, elevation_min_deg=lo, elevation_max_deg=hi)
    obs = box_observation(BOXES, sensor=hdl32)
    geo = hdl32.geometry()
    valid = obs.ranges[-1] > 0
    xyz = geo.directions()[valid] * obs.ranges[-1][valid, None]
    with pytest.raises(PointCloudError, match="another beam layout"):
        cloud_to_scan(xyz, SENSOR)
    ring = np.broadcast_to(np.arange(32)[:, None], valid.shape)[valid]
    with_ring = np.column_stack([xyz, np.zeros(len(xyz)), ring])
    with pytest.raises(
        PointCloudError,
        match=r"ring field goes up to \d+ \(\d+ rings\?\) but the sensor spec has 16",
    ):
        cloud_to_scan(with_ring, SENSOR)


def test_another_vertical_field_of_view_is_refused():
    hires = SensorSpec(elevation_min_deg=-10.0, elevation_max_deg=10.0)  # VLP-16 Hi-Res
    obs = box_observation(BOXES, sensor=hires)
    valid = obs.ranges[-1] > 0
    xyz = hires.geometry().directions()[valid] * obs.ranges[-1][valid, None]
    with pytest.raises(PointCloudError, match=r"-15 to 15 deg"):
        cloud_to_scan(xyz, SENSOR)


def test_mount_height_far_from_the_spec_errors_and_a_bit_off_warns():
    def xyz(mount):
        obs = box_observation(BOXES, sensor=SensorSpec(mount_height=mount))
        valid = obs.ranges[-1] > 0
        return SENSOR.geometry().directions()[valid] * obs.ranges[-1][valid, None]

    with pytest.raises(PointCloudError, match=r"1\.80 m below the sensor.*mount height is 0\.6"):
        cloud_to_scan(xyz(1.8), SENSOR)
    out = cloud_to_scan(xyz(0.9), SENSOR)
    assert out.mount_height == pytest.approx(0.9, abs=0.01)
    assert any(w.startswith("mount_height") for w in out.warnings)


def test_top_down_ring_numbering_is_flipped(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)
    pts[:, 4] = 15 - pts[:, 4]
    out = cloud_to_scan(pts, SENSOR)
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-5, atol=1e-5)
    assert any(w.startswith("ring_order") for w in out.warnings)


def test_elevation_field_holding_a_sine_is_not_read(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("elevation", "<f4")]
    cloud = np.zeros(len(pts), dtype)
    for i, name in enumerate("xyz"):
        cloud[name] = pts[:, i]
    cloud["elevation"] = pts[:, 2] / np.linalg.norm(pts[:, :3], axis=1)  # a sine, not an angle
    out = cloud_to_scan(cloud, SENSOR)
    np.testing.assert_allclose(out.scan.ranges, ranges, rtol=1e-5, atol=1e-5)


def test_nearest_return_per_cell_and_irregular_azimuth_steps():
    # Two returns in one cell (a doubled column): the nearer one and its intensity stay.
    az = np.deg2rad(0.1)  # centre of the column right of straight ahead... or left: any one
    el = np.deg2rad(-1.0)  # ring 7
    d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    ground = box_observation([])
    pts = _points(ground.ranges[-1], ground.intensity[-1])[:, :4]
    extra = np.array([[*(5.0 * d), 80.0], [*(3.0 * d), 20.0]])
    out = cloud_to_scan(np.concatenate([pts, extra]), SENSOR)
    col = int(np.floor((az + np.pi) / np.deg2rad(0.2)))
    assert out.scan.ranges[7, col] == pytest.approx(3.0)
    assert out.scan.intensity[7, col] == 20
    # Skipped columns stay empty (no return), nothing is interpolated.
    keep = np.ones(len(pts), bool)
    keep[::7] = False
    thin = cloud_to_scan(pts[keep], SENSOR)
    assert thin.n_returns == keep.sum()


def test_too_few_returns_flag_the_scan(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)[:, :3]
    out = cloud_to_scan(pts[:: len(pts) // 500], SENSOR)
    assert out.low_returns
    assert any(w.startswith("few_returns") for w in out.warnings)
    assert not cloud_to_scan(pts, SENSOR).low_returns


def test_real_hesai_xt16_scan():
    out = cloud_to_scan(XT16, SENSOR)
    assert out.n_points == 26287
    per_ring = (out.scan.ranges > 0).sum(axis=1)
    assert np.all(per_ring > 500)  # all 16 rings recognised from elevation alone
    assert out.n_returns > 20000
    assert 0.8 <= out.mount_height <= 1.0  # the README: floor about 0.8-1.0 m below
    assert any(w.startswith("intensity_missing") for w in out.warnings)
    assert any(w.startswith("mount_height") for w in out.warnings)
    assert not out.low_returns


def test_real_vlp16_quirks_empty_low_rings_and_returns_on_the_robot(sim_scan):
    ranges, intensity = sim_scan
    pts = _points(ranges, intensity)
    keep = (pts[:, 4] > 4) | ((pts[:, 4] >= 1) & (np.arange(len(pts)) % 20 == 0))
    pts = pts[keep]  # ring 0 empty, rings 1-4 nearly so (the robot's body hides them)
    rng = np.random.default_rng(0)
    body = rng.uniform([-0.5, -0.5, -0.6], [0.5, 0.5, 0.0], (len(pts), 3))  # half within 1 m
    body = body[np.linalg.norm(body, axis=1) > 0.45]
    cloud = np.concatenate([pts[:, :3], body])
    out = cloud_to_scan(cloud, SENSOR)  # body returns lie off the rings, mostly: not refused
    lowest = out.scan.ranges[0]
    assert np.all(lowest[lowest > 0] < 1.0)  # the lowest ring holds body returns only
    assert out.mount_height == pytest.approx(0.6, abs=0.02)  # the ground, not the robot


@pytest.mark.parametrize("seed", range(4))
def test_nearest_per_cell_equals_sorting(seed):
    # The sort-free nearest return per cell picks what sorting by (cell, range) and keeping each
    # cell's first picks, ties (same cell, same range) included: the first return wins.
    rng = np.random.default_rng(seed)
    n, n_cells = 5000, 700
    cell = rng.integers(0, n_cells, n)
    ranges = np.round(rng.uniform(0.4, 30.0, n), 1)  # rounded: many exact ties
    order = np.lexsort((ranges, cell))
    want_cells, first = np.unique(cell[order], return_index=True)
    cells, pick = nearest_per_cell(cell, ranges, n_cells)
    np.testing.assert_array_equal(cells, want_cells)
    np.testing.assert_array_equal(pick, order[first])
    empty_cells, empty_pick = nearest_per_cell(np.zeros(0, np.int64), np.zeros(0), n_cells)
    assert len(empty_cells) == len(empty_pick) == 0


def test_binning_equals_a_per_point_reference():
    # Every filled cell holds its nearest on-ring return, as a plain loop over the points bins
    # them (rings by elevation, columns by azimuth), on a noisy cloud with doubled returns.
    rng = np.random.default_rng(1)
    ground = box_observation(BOXES)
    pts = _points(ground.ranges[-1], ground.intensity[-1])[:, :4]
    pts = np.concatenate([pts, pts[::3] * [1.02, 1.02, 1.02, 1.0]])
    pts[:, :3] *= 1 + rng.normal(0, 2e-3, (len(pts), 1))
    out = cloud_to_scan(pts, SENSOR)
    geo = SENSOR.geometry()
    want = np.zeros(SENSOR.shape)
    want_i = np.zeros(SENSOR.shape, np.uint8)
    tol = np.deg2rad(CloudConfig().ring_tolerance_deg)
    for x, y, z, inten in pts:
        r = float(np.sqrt(x * x + y * y + z * z))
        el = np.arctan2(z, np.hypot(x, y))
        ring = int(np.argmin(np.abs(geo.elevations - el)))
        if not (SENSOR.min_range <= r <= SENSOR.max_range) or abs(el - geo.elevations[ring]) > tol:
            continue
        col = int(np.floor((np.arctan2(y, x) + np.pi) / np.deg2rad(0.2))) % SENSOR.n_columns
        if want[ring, col] == 0 or r < want[ring, col]:
            want[ring, col], want_i[ring, col] = r, inten
    np.testing.assert_array_equal(out.scan.ranges, want.astype(np.float32))
    np.testing.assert_array_equal(out.scan.intensity, want_i)


def _numpy_binning(xyz, sensor, tol_deg):
    # The vectorised formula the compiled binning replaced: rings by elevation, columns by
    # azimuth, the first nearest return per cell.
    rng = np.sqrt((xyz**2).sum(axis=1))
    el = np.arctan2(xyz[:, 2], np.hypot(xyz[:, 0], xyz[:, 1]))
    ring, on = infer_rings(el, sensor.geometry().elevations, np.deg2rad(tol_deg))
    az = np.arctan2(xyz[:, 1], xyz[:, 0])
    res = np.deg2rad(sensor.azimuth_resolution_deg)
    col = np.floor((az + np.deg2rad(sensor.hfov_deg) / 2) / res).astype(np.int64) % sensor.n_columns
    use = np.flatnonzero(on)
    cells, pick = nearest_per_cell(ring[use] * sensor.n_columns + col[use], rng[use], 16 * 1800)
    ranges = np.zeros(16 * 1800, np.float32)
    ranges[cells] = rng[use][pick]
    return ranges.reshape(16, 1800)


def test_binning_decides_at_every_edge_as_the_exact_formula():
    # Points exactly on column edges and on the ring tolerance bounds, where the compiled
    # binning's shortcuts hand over to arctan2 and hypot, and random points in between.
    rng = np.random.default_rng(0)
    geometry = SENSOR.geometry()
    res = np.deg2rad(SENSOR.azimuth_resolution_deg)
    edges = np.arange(1800) * res - np.pi
    tol = np.deg2rad(CloudConfig().ring_tolerance_deg)
    bands = np.concatenate([geometry.elevations - tol, geometry.elevations + tol])
    az = np.concatenate([edges, rng.uniform(-np.pi, np.pi, 20000), edges + 1e-12])
    el = np.concatenate(
        [rng.choice(bands, 1800), rng.uniform(-0.3, 0.3, 20000), rng.choice(bands, 1800) - 1e-13]
    )
    r = rng.uniform(1.0, 60.0, len(az))
    xyz = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], -1)
    cfg = CloudConfig(max_off_ring_share=1.0, mount_warn=100.0, mount_error=100.0)
    out = cloud_to_scan(xyz, SENSOR, cfg=cfg)
    np.testing.assert_array_equal(out.scan.ranges, _numpy_binning(xyz, SENSOR, 0.4))


def test_numba_loads_with_the_first_binned_cloud_not_on_import():
    # A process that imports the binning pays numba's memory (about 130 MB) only once it bins.
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from mtgnav.sensors.pointcloud import cloud_to_scan\n"
        "from mtgnav.spec import SensorSpec\n"
        "print('numba' in sys.modules, 'torch' in sys.modules)\n"
        "t = np.tan(np.deg2rad(15.0))\n"  # the lowest and the highest ring, 5 m out
        "cloud_to_scan(np.array([[5.0, 0.0, -5 * t], [0.0, 5.0, 5 * t]]), SensorSpec())\n"
        "print('numba' in sys.modules)\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    ).stdout.split()
    assert out == ["False", "False", "True"]
