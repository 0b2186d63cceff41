"""Specification of pedestrians: routes on walkable cells, closed-form motion, cylinders."""

import numpy as np
import pytest

from mtgnav.world.campus import CampusConfig, generate_campus
from mtgnav.world.classes import NUM_CLASSES, Cls
from mtgnav.world.grid import SemanticMap
from mtgnav.world.people import Crowd, PeopleConfig

PAVED = [int(Cls.SIDEWALK), int(Cls.CROSSWALK)]


@pytest.fixture(scope="module")
def plus_map():
    """A 40 m x 40 m lawn with buildings in the corners and a 3 m wide sidewalk cross."""
    c = np.full((400, 400), int(Cls.GRASS), dtype=np.uint8)
    c[185:215, :] = Cls.SIDEWALK
    c[:, 185:215] = Cls.SIDEWALK
    c[190:210, 300:330] = Cls.CROSSWALK
    c[:100, :100] = Cls.BUILDING
    c[300:, 300:] = Cls.BUILDING
    return SemanticMap(c, 0.1, (10.0, -5.0), "plus")


@pytest.fixture(scope="module")
def campus():
    return generate_campus(CampusConfig(size_m=(80.0, 80.0)), 11)


def on_allowed(m: SemanticMap, crowd: Crowd, xy: np.ndarray) -> np.ndarray:
    """(..., P) whether each person's point lies on a class that person may walk on."""
    lut = np.zeros((2, NUM_CLASSES), dtype=bool)
    lut[:, PAVED] = True
    lut[1, int(Cls.GRASS)] = True
    return lut[crowd.on_grass.astype(int), m.lookup(xy)]


def test_config_rejects_bad_values():
    for kwargs, match in [
        ({"density": -1.0}, "density"),
        ({"count": -3}, "count"),
        ({"speed": (1.6, 0.8)}, "speed"),
        ({"radius": (0.0, 0.3)}, "radius"),
        ({"height": (float("inf"), 2.0)}, "height"),
        ({"grass_share": 1.2}, "grass_share"),
        ({"standing_share": -0.1}, "standing_share"),
        ({"waypoints": 1}, "waypoints"),
        ({"leg_length": (0.0, 5.0)}, "leg_length"),
    ]:
        with pytest.raises(ValueError, match=match):
            PeopleConfig(**kwargs)


def test_spawn_is_deterministic_per_seed(plus_map):
    cfg = PeopleConfig(count=30)
    a, b, c = (Crowd.spawn(plus_map, cfg, s) for s in (1, 1, 2))
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.cylinders(12.5), b.cylinders(12.5))
    assert not np.allclose(a.positions(12.5), c.positions(12.5))


def test_positions_are_stateless(plus_map):
    crowd = Crowd.spawn(plus_map, PeopleConfig(count=20), 0)
    first = crowd.positions(7.0)
    crowd.positions(1000.0)
    crowd.positions(-3.0)
    np.testing.assert_array_equal(crowd.positions(7.0), first)


def test_count_follows_density_of_paved_area(plus_map):
    paved_m2 = np.isin(plus_map.classes, PAVED).sum() * plus_map.resolution**2
    crowd = Crowd.spawn(plus_map, PeopleConfig(density=100.0), 0)
    assert len(crowd) == round(100.0 * paved_m2 / 1e4)
    assert len(Crowd.spawn(plus_map, PeopleConfig(density=100.0, count=7), 0)) == 7


def test_shares_are_exact(plus_map):
    crowd = Crowd.spawn(plus_map, PeopleConfig(count=40, grass_share=0.25, standing_share=0.5), 3)
    assert crowd.on_grass.sum() == 10
    assert (crowd.speed == 0).sum() == 20


def test_people_stay_on_walkable_cells(plus_map, campus):
    for m in (plus_map, campus):
        crowd = Crowd.spawn(m, PeopleConfig(count=60, grass_share=0.3), 5)
        assert on_allowed(m, crowd, crowd.waypoints.transpose(1, 0, 2)).all(), m.name
        t = np.linspace(0.0, 300.0, 151)
        xy = np.stack([crowd.positions(ti) for ti in t])  # (T, P, 2)
        assert on_allowed(m, crowd, xy).mean() > 0.99, m.name
        paved = ~crowd.on_grass
        assert np.isin(m.lookup(xy[:, paved]), PAVED).mean() > 0.99, m.name


def test_people_walk_real_routes(campus):
    crowd = Crowd.spawn(campus, PeopleConfig(count=60, standing_share=0.0), 4)
    lo, hi = PeopleConfig().leg_length
    assert np.median(crowd.route_length) > 2 * lo
    span = np.ptp(np.stack([crowd.positions(t) for t in np.linspace(0, 120, 61)]), axis=0)
    assert (np.hypot(*span.T) > 3.0).mean() > 0.8  # most people get somewhere


def test_people_move_at_their_speed(plus_map):
    cfg = PeopleConfig(count=50, standing_share=0.2)
    crowd = Crowd.spawn(plus_map, cfg, 6)
    moving = crowd.speed > 0
    assert ((crowd.speed[moving] >= cfg.speed[0]) & (crowd.speed[moving] <= cfg.speed[1])).all()
    dt = 0.05
    for t in (0.0, 13.3, 77.7):
        step = np.linalg.norm(crowd.positions(t + dt) - crowd.positions(t), axis=1) / dt
        assert (step <= crowd.speed + 1e-9).all()  # never faster, corners only cut it short
        assert np.isclose(step[moving], crowd.speed[moving], rtol=1e-6).mean() > 0.85
        assert (step[~moving] == 0).all()


def test_routes_are_walked_back_and_forth(plus_map):
    crowd = Crowd.spawn(plus_map, PeopleConfig(count=10, standing_share=0.0), 8)
    k = int(np.argmax(crowd.route_length))
    period = 2 * crowd.route_length[k] / crowd.speed[k]
    for t in (0.0, 4.2, 19.0):
        np.testing.assert_allclose(crowd.positions(t)[k], crowd.positions(t + period)[k], atol=1e-9)
    t = np.linspace(0.0, period, 2001)
    xy = np.stack([crowd.positions(ti)[k] for ti in t])
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert step.max() <= crowd.speed[k] * (t[1] - t[0]) + 1e-9  # no jumps, also at the ends
    ends = crowd.waypoints[k, [0, -1]]
    assert np.linalg.norm(xy[:, None] - ends[None], axis=-1).min(axis=0).max() < 0.1  # both ends


def test_cylinders_and_near(plus_map):
    cfg = PeopleConfig(count=40)
    crowd = Crowd.spawn(plus_map, cfg, 9)
    cyl = crowd.cylinders(5.0)
    assert cyl.shape == (40, 4) and cyl.dtype == np.float64
    np.testing.assert_array_equal(cyl[:, :2], crowd.positions(5.0))
    assert ((cyl[:, 2] >= cfg.radius[0]) & (cyl[:, 2] <= cfg.radius[1])).all()
    assert ((cyl[:, 3] >= cfg.height[0]) & (cyl[:, 3] <= cfg.height[1])).all()
    centre = np.array([30.0, 15.0])
    near = crowd.near(centre, 6.0, 5.0)
    reach = np.hypot(*(cyl[:, :2] - centre).T) <= 6.0 + cyl[:, 2]
    np.testing.assert_array_equal(near, cyl[reach])
    assert 0 < len(near) < len(cyl)


def test_empty_crowd(plus_map):
    for crowd in (Crowd.spawn(plus_map, PeopleConfig(count=0), 0), Crowd.empty()):
        assert len(crowd) == 0
        assert crowd.positions(3.0).shape == (0, 2)
        assert crowd.cylinders(3.0).shape == (0, 4)
        assert crowd.near(np.zeros(2), 10.0, 3.0).shape == (0, 4)
    no_walk = SemanticMap(np.full((50, 50), int(Cls.GRASS), dtype=np.uint8))
    assert len(Crowd.spawn(no_walk, PeopleConfig(), 0)) == 0
