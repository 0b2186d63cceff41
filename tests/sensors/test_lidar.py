"""The simulated VLP-16 on hand-made scenes whose ranges follow from plain geometry."""

import json

import numpy as np
import pytest
from lidar_golden import GOLDEN, golden_scans

from mtgnav.config import ConfigError
from mtgnav.sensors.lidar import Lidar, LidarConfig
from mtgnav.spec import SensorSpec
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap, to_map_frame
from mtgnav.world.scene import Scene, build_scene

CLEAN = LidarConfig(range_noise_std=0.0, dropout=0.0, intensity_noise_std=0.0)
VLP16 = SensorSpec()
AHEAD = (899, 900)  # columns at azimuth -0.1 and +0.1 deg
RNG = np.random.default_rng


def layers(h=200, w=400, res=0.1) -> dict:
    """Flat empty scene layers (H, W) with uniform reflectivities; tests add what they need."""
    z = np.zeros((h, w))
    return {
        "ground_z": z.copy(),
        "solid_top": z.copy(),
        "canopy_bottom": z.copy(),
        "canopy_top": z.copy(),
        "ground_refl": np.full((h, w), 50),
        "solid_refl": np.full((h, w), 70),
        "canopy_refl": np.full((h, w), 40),
        "resolution": res,
    }


def wall_scene(x0=15.0, height=3.0, h=200, w=400) -> Scene:
    """A 1 m thick wall from x = x0 [m] across the whole map."""
    d = layers(h, w)
    d["solid_top"][:, round(x0 * 10) : round(x0 * 10) + 10] = height
    return Scene(**d)


def horizontal(lidar: Lidar, s, ring: int, col: int) -> float:
    """Range of a beam that travels horizontal distance s [m]."""
    g = lidar.geometry
    return s / (np.cos(g.elevations[ring]) * np.cos(g.azimuths[col]))


def test_wall_range_and_height():
    lidar = Lidar(VLP16, CLEAN)
    scan = lidar.scan(wall_scene(15.0, 3.0), (5.0, 10.0, 0.0))
    el = lidar.geometry.elevations
    for j in AHEAD:
        for i in range(16):
            z = 0.6 + 10.0 * np.tan(el[i])
            if el[i] < 0 and 0.6 / np.tan(-el[i]) < 10.0:
                expected = 0.6 / np.sin(-el[i])  # the ground comes first
            elif z < 3.0:
                expected = horizontal(lidar, 10.0, i, j)
            else:
                expected = 0.0  # passes over the wall, nothing behind
            assert scan.ranges[i, j] == pytest.approx(expected, abs=1e-3), (i, j)
    assert np.count_nonzero(scan.ranges[:, 900] == 0) == 1  # only the +15 deg ring passes
    cos_wall = np.cos(el[8]) * np.cos(lidar.geometry.azimuths[900])
    wall = 70 * (1 - 0.5 * (1 - cos_wall)) * (1 - 0.2 * scan.ranges[8, 900] / 100)
    ground = 50 * (1 - 0.5 * (1 - np.sin(-el[2]))) * (1 - 0.2 * scan.ranges[2, 900] / 100)
    assert scan.intensity[8, 900] == round(wall) and scan.intensity[2, 900] == round(ground)


def test_downward_ring_hits_flat_ground_at_h_over_sin():
    lidar = Lidar(VLP16, CLEAN)
    scan = lidar.scan(Scene(**layers()), (20.0, 10.0, 0.3))
    for i, el in enumerate(lidar.geometry.elevations[:3]):
        assert np.allclose(scan.ranges[i], 0.6 / np.sin(-el), atol=1e-3)
    assert np.all(scan.ranges[8:] == 0)  # upward rings: nothing to hit


@pytest.mark.parametrize("bottom", [2.0, 0.5])
def test_rays_pass_under_canopy_and_hit_it_at_its_height(bottom):
    d = layers()
    d["canopy_bottom"][:, 100:200] = bottom  # x in [10, 20) m
    d["canopy_top"][:, 100:200] = 4.0
    d["solid_top"][:, 250:260] = 10.0  # wall at x = 25 m
    lidar = Lidar(VLP16, CLEAN)
    scan = lidar.scan(Scene(**d), (5.0, 10.0, 0.0))
    tan = np.tan(lidar.geometry.elevations)
    j = 900
    if bottom == 2.0:
        assert scan.ranges[8, j] == pytest.approx(horizontal(lidar, 20.0, 8, j), abs=1e-3)
        s_bottom = (2.0 - 0.6) / tan[15]  # rises into the slab from below
        assert scan.ranges[15, j] == pytest.approx(horizontal(lidar, s_bottom, 15, j), abs=1e-3)
        assert scan.intensity[15, j] == 40
    else:
        assert scan.ranges[8, j] == pytest.approx(horizontal(lidar, 5.0, 8, j), abs=1e-3)
        assert scan.ranges[15, j] == pytest.approx(horizontal(lidar, 5.0, 15, j), abs=1e-3)


def test_shallow_ring_rises_into_a_far_canopy():
    d = layers(200, 1000)
    d["canopy_bottom"][:, 450:950] = 2.0  # x in [45, 95) m, far beyond the ground hits
    d["canopy_top"][:, 450:950] = 4.0
    lidar = Lidar(VLP16, CLEAN)
    scan = lidar.scan(Scene(**d), (5.0, 10.0, 0.0))
    s_bottom = 1.4 / np.tan(lidar.geometry.elevations[8])
    assert scan.ranges[8, 900] == pytest.approx(horizontal(lidar, s_bottom, 8, 900), abs=1e-3)
    assert scan.ranges[9, 900] == pytest.approx(horizontal(lidar, 40.0, 9, 900), abs=1e-3)


def test_canopy_top_seen_from_above():
    d = layers()
    d["canopy_bottom"][:, 200:300] = 2.0  # x in [20, 30) m
    d["canopy_top"][:, 200:300] = 4.0
    lidar = Lidar(SensorSpec(mount_height=10.0), LidarConfig(range_noise_std=0.0, dropout=0.0))
    scan = lidar.scan(Scene(**d), (5.0, 10.0, 0.0))
    el = lidar.geometry.elevations[0]
    assert scan.ranges[0, 900] == pytest.approx(6.0 / np.sin(-el), abs=1e-3)


def test_curb_side_top_and_robot_standing_on_it():
    d = layers()
    d["ground_z"][:, 110:200] = 0.12  # curb area x in [11, 20) m
    scene = Scene(**d)
    lidar = Lidar(VLP16, CLEAN)
    el = lidar.geometry.elevations
    scan = lidar.scan(scene, (5.0, 10.0, 0.0))
    j = 900
    assert el[5] == pytest.approx(np.deg2rad(-5))
    assert scan.ranges[5, j] == pytest.approx(horizontal(lidar, 6.0, 5, j), abs=1e-3)  # side
    s_top = 0.48 / np.tan(-el[6])  # crosses z = 0.12 above the curb
    assert scan.ranges[6, j] == pytest.approx(horizontal(lidar, s_top, 6, j), abs=1e-3)
    on_curb = lidar.scan(scene, (15.0, 10.0, 0.0))
    assert np.allclose(on_curb.ranges[0], 0.6 / np.sin(-el[0]), atol=1e-3)


def test_person_is_hit_and_occludes_the_wall():
    lidar = Lidar(VLP16, CLEAN)
    scene = wall_scene(25.0, 10.0)
    people = np.array([[13.0, 10.0, 0.3, 1.7]])
    scan = lidar.scan(scene, (5.0, 10.0, 0.0), people)
    clear = lidar.scan(scene, (5.0, 10.0, 0.0), np.zeros((0, 4)))
    j = 900
    az = lidar.geometry.azimuths[j]
    s_in = 8.0 * np.cos(az) - np.sqrt(0.3**2 - (8.0 * np.sin(az)) ** 2)
    r_person = s_in / np.cos(lidar.geometry.elevations[8])
    assert scan.ranges[8, j] == pytest.approx(r_person, abs=1e-3)
    assert clear.ranges[8, j] == pytest.approx(horizontal(lidar, 20.0, 8, j), abs=1e-3)
    assert scan.ranges[15, j] == clear.ranges[15, j] > 20  # passes over the head
    for j in (0, 1200):  # behind the sensor and off to the side: the person is not in the way
        assert np.array_equal(scan.ranges[:, j], clear.ranges[:, j])
    assert np.any(clear.ranges[:, 0] > 0)
    short = np.array([[5.0, 16.0, 0.5, 0.3]])  # 6 m to the left, seen from above
    top = lidar.scan(scene, (5.0, 10.0, 0.0), short).ranges[6, 1350]
    assert top == pytest.approx(0.3 / np.sin(-lidar.geometry.elevations[6]), abs=1e-3)
    with pytest.raises(ValueError, match="people"):
        lidar.scan(scene, (5.0, 10.0, 0.0), np.zeros((2, 3)))


@pytest.mark.parametrize("max_range, expected", [(100.0, 0.0), (150.0, 120.0)])
def test_beyond_max_range_gives_no_return(max_range, expected):
    scene = wall_scene(125.0, 10.0, h=100, w=1300)
    sensor = SensorSpec(max_range=max_range)
    lidar = Lidar(sensor, LidarConfig(range_noise_std=0.0, dropout=0.0))
    scan = lidar.scan(scene, (5.0, 5.0, 0.0))
    assert scan.ranges[8, 900] == pytest.approx(horizontal(lidar, expected, 8, 900), abs=1e-3)


def box_scene() -> Scene:
    """A 20 m x 20 m yard closed by 10 m walls: every beam returns."""
    d = layers(200, 200)
    d["solid_top"][:] = 10.0
    d["solid_top"][5:-5, 5:-5] = 0.0
    return Scene(**d)


def test_dropout_share_matches_config():
    scene = box_scene()
    full = Lidar(VLP16, CLEAN).scan(scene, (10.0, 10.0, 0.0))
    assert np.all(full.ranges > 0)
    cfg = LidarConfig(range_noise_std=0.0, dropout=0.1)
    scan = Lidar(VLP16, cfg).scan(scene, (10.0, 10.0, 0.0), rng=RNG(0))
    assert np.mean(scan.ranges == 0) == pytest.approx(0.1, abs=0.01)
    assert np.all(scan.intensity[scan.ranges == 0] == 0)


def test_asphalt_is_darker_than_grass():
    c = np.full((200, 200), Cls.GRASS, dtype=np.uint8)
    c[:100] = Cls.ROAD  # y < 10 m
    scene = build_scene(SemanticMap(c), seed=0)
    scan = Lidar(VLP16).scan(scene, (10.0, 10.0, 0.0), rng=RNG(0))
    pts = scan.points()
    ground = pts[np.abs(pts[:, 2] + 0.6) < 0.1]
    grass, road = ground[ground[:, 1] > 0.5, 3], ground[ground[:, 1] < -0.5, 3]
    assert len(grass) > 1000 and len(road) > 1000
    assert grass.mean() > road.mean() + 8


def test_same_seed_same_scan():
    scene = box_scene()
    lidar = Lidar(VLP16)
    a = lidar.scan(scene, (8.0, 11.0, 0.4), rng=RNG(3), stamp=2.5)
    b = lidar.scan(scene, (8.0, 11.0, 0.4), rng=RNG(3))
    c = lidar.scan(scene, (8.0, 11.0, 0.4), rng=RNG(4))
    assert np.array_equal(a.ranges, b.ranges) and np.array_equal(a.intensity, b.intensity)
    assert not np.array_equal(a.ranges, c.ranges)
    assert a.stamp == 2.5
    assert np.abs(a.ranges - c.ranges)[(a.ranges > 0) & (c.ranges > 0)].max() < 0.15


def test_yaw_rotates_the_scan():
    d = layers(400, 400)
    d["solid_top"][:, 300:310] = 10.0  # north-south wall at x = 30 m
    scene = Scene(**d)
    lidar = Lidar(VLP16, CLEAN)
    az = lidar.geometry.azimuths
    res = np.deg2rad(0.2)
    for yaw, expected_az in [(0.0, 0.0), (-np.pi / 2, np.pi / 2), (np.pi / 2, -np.pi / 2)]:
        ring = lidar.scan(scene, (20.0, 20.0, yaw)).ranges[8]
        hit = np.flatnonzero(ring)
        nearest = hit[np.argmin(ring[hit])]
        assert abs(az[nearest] - expected_az) <= res / 2 + 1e-9
        assert ring[nearest] == pytest.approx(10.0 / np.cos(np.deg2rad(1)), abs=1e-3)


def test_points_match_ranges_and_scene():
    lidar = Lidar(VLP16, CLEAN)
    pose = np.array([5.0, 10.0, 0.2])
    scan = lidar.scan(wall_scene(15.0, 3.0), pose)
    pts = scan.points()
    valid = scan.ranges > 0
    assert np.allclose(np.linalg.norm(pts[:, :3], axis=1), scan.ranges[valid], atol=1e-4)
    assert np.array_equal(pts[:, 3], scan.intensity[valid])
    ring = np.broadcast_to(np.arange(16)[:, None], valid.shape)[valid]
    assert np.array_equal(pts[:, 4], ring)
    xy = to_map_frame(pts[:, :2].astype(np.float64), pose)
    z = pts[:, 2] + 0.6
    on_ground = np.abs(z) < 1e-3
    on_wall = (np.abs(xy[:, 0] - 15.0) < 1e-3) & (z > -1e-3) & (z < 3.0 + 1e-3)
    assert np.all(on_ground | on_wall)
    assert on_wall.sum() > 1000 and on_ground.sum() > 1000


def test_sensor_off_the_map_sees_into_it():
    lidar = Lidar(VLP16, CLEAN)
    scan = lidar.scan(wall_scene(15.0, 3.0), (-5.0, 10.0, 0.0))
    el = lidar.geometry.elevations
    assert scan.ranges[8, 900] == pytest.approx(horizontal(lidar, 20.0, 8, 900), abs=1e-3)
    assert scan.ranges[4, 900] == 0  # its ground hit would lie off the map
    assert scan.ranges[5, 900] == pytest.approx(0.6 / np.sin(-el[5]), abs=1e-3)


def test_field_of_view_columns_are_centred_ahead():
    sensor = SensorSpec(hfov_deg=90.0, azimuth_resolution_deg=0.5)
    g = sensor.geometry()
    assert g.shape == (16, 180)
    assert np.allclose(np.rad2deg(g.azimuths[[0, -1]]), [-44.75, 44.75])
    assert np.allclose(np.rad2deg(g.elevations[[0, 1, -1]]), [-15, -13, 15])
    scan = Lidar(sensor).scan(box_scene(), (10.0, 10.0, 0.0), rng=RNG(0))
    assert scan.ranges.shape == (16, 180)


@pytest.mark.parametrize(
    "kwargs", [{"dropout": 1.0}, {"range_noise_std": -0.01}, {"incidence_weight": 2.0}]
)
def test_lidar_config_rejects_bad_values(kwargs):
    with pytest.raises(ConfigError, match=next(iter(kwargs))):
        LidarConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_rings": 0},
        {"hfov_deg": 361.0},
        {"hfov_deg": 100.0, "azimuth_resolution_deg": 0.3},
        {"min_range": -1.0},
        {"max_range": 0.2},
        {"elevation_min_deg": 5.0, "elevation_max_deg": -5.0},
        {"mount_height": 0.0},
    ],
)
def test_sensor_spec_rejects_bad_beams_and_ranges(kwargs):
    with pytest.raises(ConfigError, match="SensorSpec"):
        SensorSpec(**kwargs)


def test_scans_are_byte_identical_to_the_golden():
    # Datasets are built from these scans: a faster simulator must not change one bit.
    assert golden_scans() == json.loads(GOLDEN.read_text())
