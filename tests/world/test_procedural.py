"""Specification of the procedural campus generator and its drawing helpers."""

import time

import numpy as np
import pytest
from scipy import ndimage

from mtgnav.world.campus import (
    CampusConfig,
    Canvas,
    generate_campus,
    rectangle_polygon,
    segment_polygon,
)
from mtgnav.world.classes import NUM_CLASSES, Cls

SMALL = CampusConfig(size_m=(80.0, 80.0))
EVERY_CLASS = {
    Cls.SIDEWALK,
    Cls.CROSSWALK,
    Cls.GRASS,
    Cls.ROAD,
    Cls.BUILDING,
    Cls.TREE,
    Cls.BUSH,
    Cls.CURB,
}


@pytest.fixture(scope="module")
def small_maps():
    return [generate_campus(SMALL, seed) for seed in range(4)]


@pytest.fixture(scope="module")
def big_map():
    """The default 200 m x 200 m campus, and how long it took [s]."""
    t0 = time.perf_counter()
    m = generate_campus(CampusConfig(), 7)
    return m, time.perf_counter() - t0


def open_direction_runs(trav: np.ndarray, res: float, xy: np.ndarray, reach: float = 5.0):
    """Number of separate fans of headings (4-degree steps) whose rays run ``reach`` [m] over
    traversable cells from each point (N, 2) [m]; 0 where every heading is open."""
    ang = np.arange(90) * (2 * np.pi / 90)
    r = np.arange(1, int(reach / 0.25) + 1) * 0.25
    unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    pts = xy[:, None, None, :] + r[None, None, :, None] * unit[None, :, None, :]
    col, row = np.floor(pts[..., 0] / res).astype(int), np.floor(pts[..., 1] / res).astype(int)
    h, w = trav.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    is_open = (inside & trav[row.clip(0, h - 1), col.clip(0, w - 1)]).all(axis=-1)
    return (is_open & ~np.roll(is_open, 1, axis=1)).sum(axis=1)


def sample_cells(mask: np.ndarray, res: float, n: int) -> np.ndarray:
    """Centres (n, 2) [m] of n cells drawn from ``mask`` (fixed seed)."""
    cells = np.flatnonzero(mask)
    pick = cells[np.random.default_rng(0).integers(len(cells), size=n)]
    rc = np.stack(np.unravel_index(pick, mask.shape), axis=-1)
    return (rc[:, ::-1] + 0.5) * res


# ---- config -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size_m": (30.0, 80.0)}, "size_m"),
        ({"size_m": (float("nan"), 80.0)}, "size_m"),
        ({"resolution": 0.0}, "resolution"),
        ({"resolution": 1.0}, "resolution"),
        ({"road_width": (8.0, 6.0)}, "road_width"),
        ({"sidewalk_width": (0.0, 2.0)}, "sidewalk_width"),
        ({"curb_width": (0.05, 0.1)}, "curb_width"),
        ({"pond_prob": 1.5}, "pond_prob"),
        ({"verge_prob": -0.1}, "verge_prob"),
        ({"tree_density": -1.0}, "tree_density"),
        ({"road_spacing": 10.0}, "road_spacing"),
        ({"max_path_length": 1.0}, "max_path_length"),
        ({"road_angle_jitter_deg": 45.0}, "road_angle_jitter_deg"),
        ({"crosswalk_spacing": 0.0}, "crosswalk_spacing"),
    ],
)
def test_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CampusConfig(**kwargs)


def test_curb_must_span_a_cell_at_coarse_resolution():
    with pytest.raises(ValueError, match="one cell"):
        CampusConfig(resolution=0.25)
    CampusConfig(resolution=0.25, curb_width=(0.25, 0.3))


# ---- determinism and metadata -------------------------------------------------------------------


def test_same_seed_same_world_other_seed_other_world():
    a, b, c = (generate_campus(SMALL, s) for s in (3, 3, 4))
    np.testing.assert_array_equal(a.classes, b.classes)
    assert (a.classes != c.classes).mean() > 0.05


def test_map_metadata_follows_config():
    m = generate_campus(
        CampusConfig(size_m=(120.0, 60.0), resolution=0.2, curb_width=(0.2, 0.3)), 5
    )
    assert m.shape == (300, 600)  # rows = y = 60 m, cols = x = 120 m
    assert m.resolution == 0.2 and m.origin == (0.0, 0.0) and m.name == "campus-5"
    assert m.extent == (0.0, 120.0, 0.0, 60.0)


def test_big_world_is_fast_and_complete(big_map):
    m, seconds = big_map
    assert m.shape == (2000, 2000)
    assert set(np.unique(m.classes).tolist()) >= {int(c) for c in EVERY_CLASS}
    assert seconds < 10.0  # typically ~0.3 s; see benchmarks/bench_campus.py


# ---- content ------------------------------------------------------------------------------------


def test_class_values_valid_and_every_class_appears(small_maps):
    for m in small_maps:
        assert m.classes.dtype == np.uint8 and m.classes.max() < NUM_CLASSES
        present = set(np.unique(m.classes).tolist())
        assert int(Cls.UNKNOWN) not in present
        assert present >= {int(c) for c in EVERY_CLASS}, m.name


def test_density_knobs_switch_features():
    bare = generate_campus(
        CampusConfig(size_m=(80.0, 80.0), building_density=0, tree_density=0, pond_prob=0.0), 2
    )
    assert not (bare.classes == Cls.BUILDING).any()
    assert not (bare.classes == Cls.WATER).any()
    pond = generate_campus(CampusConfig(size_m=(80.0, 80.0), pond_prob=1.0), 2)
    assert (pond.classes == Cls.WATER).sum() * pond.resolution**2 > 30.0  # at least ~6 m across


def test_roads_are_fenced_by_curbs_except_at_crosswalks(small_maps, big_map):
    ok = np.zeros(NUM_CLASSES, dtype=bool)
    ok[[Cls.ROAD, Cls.CURB, Cls.CROSSWALK]] = True
    for m in [*small_maps, big_map[0]]:
        c = m.classes
        for a, b in (
            (c[1:], c[:-1]),
            (c[:-1], c[1:]),
            (c[:, 1:], c[:, :-1]),
            (c[:, :-1], c[:, 1:]),
        ):
            assert not ((a == Cls.ROAD) & ~ok[b]).any(), m.name
        assert (c == Cls.CURB).sum() > 0


def test_every_crosswalk_ramps_onto_sidewalk(small_maps):
    for m in small_maps:
        labels, n = ndimage.label(m.classes == Cls.CROSSWALK)
        assert n >= 2
        walk = m.classes == Cls.SIDEWALK
        touching = np.unique(labels[ndimage.binary_dilation(walk) & (labels > 0)])
        assert len(touching) == n, m.name


def test_sidewalk_network_is_one_piece(small_maps, big_map):
    for m in [*small_maps, big_map[0]]:
        labels, n = ndimage.label(m.traversable("sidewalk"))
        sizes = np.bincount(labels.ravel())[1:]
        assert sizes.max() / sizes.sum() > 0.8, m.name


def test_narrow_sidewalks_run_right_beside_roads(small_maps):
    for m in small_maps:
        to_road = ndimage.distance_transform_edt(m.classes != Cls.ROAD) * m.resolution
        walk = m.classes == Cls.SIDEWALK
        assert (walk & (to_road <= 0.5)).sum() * m.resolution > 50.0, m.name  # > 50 m of edge
        at_curb = walk[(to_road > 0.3) & (to_road <= 0.6)].mean()
        behind = walk[(to_road > 4.0) & (to_road <= 5.0)].mean()  # past a 1.5-3 m sidewalk
        assert at_curb > 2 * behind, m.name


def test_paths_form_junctions(small_maps, big_map):
    for m in [*small_maps, big_map[0]]:
        trav = m.traversable("sidewalk")
        runs = open_direction_runs(trav, m.resolution, sample_cells(trav, m.resolution, 1000))
        assert (runs == 2).sum() > 100, m.name  # plain corridors
        assert (runs >= 3).sum() > 20, m.name  # junctions with three or more ways on
        assert (runs >= 4).sum() > 3, m.name


def test_trees_stand_right_beside_paths(small_maps):
    for m in small_maps:
        tree = m.classes == Cls.TREE
        beside = tree & ndimage.binary_dilation(m.classes == Cls.SIDEWALK)
        assert beside.sum() > 20, m.name
        assert tree.mean() > 0.005, m.name


def test_lawn_paths_reach_beyond_road_sidewalks(big_map):
    m = big_map[0]
    walk = m.classes == Cls.SIDEWALK
    road_band = ndimage.distance_transform_edt(m.classes != Cls.ROAD) * m.resolution < 5.0
    assert (walk & ~road_band).sum() > 5 * (walk & road_band).sum() // 10


# ---- helpers ------------------------------------------------------------------------------------


def test_canvas_polygon_covers_cells_inside_with_rows_northwards():
    canvas = Canvas((50, 40), 0.1)
    canvas.polygon(np.array([[1.0, 2.0], [3.0, 2.0], [3.0, 2.5], [1.0, 2.5]]))
    mask = canvas.mask()
    assert mask.shape == (50, 40) and mask.dtype == bool
    expected = np.zeros_like(mask)
    expected[20:25, 10:30] = True  # cells with centres at y in [2.0, 2.5] m, x in [1.0, 3.0] m
    np.testing.assert_array_equal(mask, expected)


def test_canvas_disc_and_segment_match_geometry():
    res = 0.1
    canvas = Canvas((60, 60), res)
    rows, cols = np.indices((60, 60))
    xy = np.stack([cols + 0.5, rows + 0.5], axis=-1) * res  # cell centres [m]
    centre, radius = np.array([3.0, 2.04]), 1.0
    canvas.disc(centre, radius)
    mask = canvas.mask()
    inside = np.linalg.norm(xy - centre, axis=-1) <= radius
    assert abs(int(mask.sum()) - int(inside.sum())) <= 0.03 * inside.sum()  # unbiased area
    assert (mask ^ inside).sum() <= 0.3 * 2 * np.pi * radius / res  # errs only at the rim
    assert mask[20, 30] and not mask[30, 20]  # row = y

    canvas = Canvas((60, 60), res)
    p0, p1, width = np.array([0.5, 0.5]), np.array([5.0, 4.0]), 1.0
    canvas.segment(p0, p1, width)
    d = p1 - p0
    t = np.clip(((xy - p0) @ d) / (d @ d), 0.0, 1.0)
    dist = np.linalg.norm(xy - (p0 + t[..., None] * d), axis=-1)
    mask = canvas.mask()
    assert mask[dist < width / 2 - res].all()
    assert not mask[dist > width / 2 + res].any()


def test_polygon_helpers():
    quad = segment_polygon(np.array([0.0, 0.0]), np.array([4.0, 0.0]), 2.0)
    np.testing.assert_allclose(quad, [[0, 1], [4, 1], [4, -1], [0, -1]])
    rect = rectangle_polygon(np.array([1.0, 1.0]), (4.0, 2.0), np.pi / 2)
    np.testing.assert_allclose(np.sort(rect[:, 0]), [0, 0, 2, 2], atol=1e-12)
    np.testing.assert_allclose(np.sort(rect[:, 1]), [-1, -1, 3, 3], atol=1e-12)
