"""Near obstacles on procedural campuses: street furniture, parked vehicles, fences, barriers,
alleys and halls (class OBSTACLE), and how the scene raises them."""

import numpy as np
import pytest
from scipy import ndimage

from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.classes import PROFILES, Cls, traversable_lut
from mtgnav.world.scene import SceneConfig, build_scene

NO_OBSTACLES = dict(
    bollard_row_density=0.0,
    bench_density=0.0,
    parking_prob=0.0,
    bike_rack_prob=0.0,
    fence_prob=0.0,
    barrier_density=0.0,
    alley_density=0.0,
    hall_density=0.0,
)
MID = CampusConfig(size_m=(120.0, 120.0))


@pytest.fixture(scope="module")
def maps():
    return [generate_campus(MID, seed) for seed in range(3)]


def test_same_seed_same_obstacles():
    a, b = generate_campus(MID, 4), generate_campus(MID, 4)
    assert np.array_equal(a.classes, b.classes)
    assert not np.array_equal(a.classes, generate_campus(MID, 5).classes)


def test_obstacles_are_common_near_sidewalks(maps):
    for m in maps:
        c = m.classes
        ob = c == Cls.OBSTACLE
        assert ob.any(), m.name
        walk = c == Cls.SIDEWALK
        d = ndimage.distance_transform_edt(~ob) * m.resolution
        assert (d[walk] <= 5.0).mean() > 0.05, m.name


def test_obstacles_replace_sidewalk_cells_only():
    # With halls and alleys off, the layout is the same with and without street furniture.
    base = dict(NO_OBSTACLES)
    bare = generate_campus(CampusConfig(size_m=(120.0, 120.0), **base), 2)
    furnished = dict(base, bollard_row_density=20.0, bench_density=30.0, barrier_density=10.0)
    furnished |= dict(parking_prob=1.0, bike_rack_prob=1.0, fence_prob=1.0)
    full = generate_campus(CampusConfig(size_m=(120.0, 120.0), **furnished), 2)
    ob = full.classes == Cls.OBSTACLE
    assert ob.sum() > 500
    assert (bare.classes[ob] == Cls.SIDEWALK).all()
    assert np.array_equal(bare.classes[~ob], full.classes[~ob])


def test_no_obstacle_densities_no_obstacles():
    m = generate_campus(CampusConfig(size_m=(120.0, 120.0), **NO_OBSTACLES), 1)
    assert not (m.classes == Cls.OBSTACLE).any()


def test_obstacles_keep_the_walkable_network_in_one_piece(maps):
    for m in maps:
        labels, _ = ndimage.label(m.traversable("sidewalk"))
        sizes = np.bincount(labels.ravel())[1:]
        assert sizes.max() / sizes.sum() > 0.9, m.name


def test_obstacle_knobs_are_validated():
    with pytest.raises(ValueError, match="bench_density"):
        CampusConfig(bench_density=-1.0)
    with pytest.raises(ValueError, match="fence_prob"):
        CampusConfig(fence_prob=1.5)


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_obstacle_is_never_traversable(profile):
    assert not traversable_lut(profile)[int(Cls.OBSTACLE)]


def test_scene_raises_obstacles_within_their_height_range(maps):
    cfg = SceneConfig(obstacle_height=(0.6, 1.2))
    m = maps[0]
    s = build_scene(m, cfg, seed=3)
    ob = m.classes == Cls.OBSTACLE
    h = s.solid_top[ob] - s.ground_z[ob]
    assert h.min() >= 0.6 - 1e-5 and h.max() <= 1.2 + 1e-5
    assert (s.solid_refl[ob] > 0).mean() > 0.9
    # one height per 8-connected obstacle
    lab, n = ndimage.label(ob, structure=np.ones((3, 3), bool))
    k = int(np.argmax(np.bincount(lab.ravel())[1:])) + 1
    assert np.ptp(s.solid_top[lab == k]) < 1e-5


def test_scene_rejects_bad_obstacle_height():
    from mtgnav.config import ConfigError

    with pytest.raises(ConfigError, match="obstacle_height"):
        SceneConfig(obstacle_height=(1.0, 0.5))
