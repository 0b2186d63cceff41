"""The 3D scene raised from a semantic map: heights, trees, reflectivities, coarse blocks."""

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap
from mtgnav.world.scene import Scene, SceneConfig, build_scene


def _map(h=200, w=200, fill=Cls.SIDEWALK) -> np.ndarray:
    return np.full((h, w), fill, dtype=np.uint8)


def test_one_height_per_building_within_range():
    c = _map()
    c[10:40, 10:50] = Cls.BUILDING
    c[100:150, 100:120] = Cls.BUILDING
    s = build_scene(SemanticMap(c), SceneConfig(building_height=(6.0, 20.0)), seed=3)
    a, b = s.solid_top[10:40, 10:50], s.solid_top[100:150, 100:120]
    assert np.ptp(a) == 0 and np.ptp(b) == 0
    assert 6 <= a[0, 0] <= 20 and 6 <= b[0, 0] <= 20 and a[0, 0] != b[0, 0]
    assert np.ptp(s.solid_refl[10:40, 10:50]) == 0
    no_building = c != Cls.BUILDING
    assert np.all(s.solid_top[no_building] == s.ground_z[no_building])


def test_curb_raises_ground_only_on_curb_cells():
    c = _map()
    c[:, 50:52] = Cls.CURB
    s = build_scene(SemanticMap(c), SceneConfig(curb_height=0.15), seed=0)
    assert np.allclose(s.ground_z[:, 50:52], 0.15)
    assert np.all(s.ground_z[:, :50] == 0) and np.all(s.ground_z[:, 52:] == 0)
    assert s.top[0, 50] == pytest.approx(0.15)


def test_bushes_are_low_solid_columns():
    c = _map(fill=Cls.GRASS)
    c[20:30, 20:60] = Cls.BUSH
    cfg = SceneConfig(bush_height=(0.5, 1.3), bush_roughness=0.05)
    s = build_scene(SemanticMap(c), cfg, seed=1)
    tops = s.solid_top[20:30, 20:60]
    assert 0.3 < tops.min() and tops.max() < 1.5
    assert abs(np.median(tops) - tops.mean()) < 0.05  # one height per bush plus jitter
    off = c != Cls.BUSH  # the lawn: nothing above its tufts of blades
    assert np.all(s.solid_top[off] - s.ground_z[off] <= cfg.blade_height[1] + 1e-6)


def test_tree_has_trunk_at_centre_and_wider_canopy():
    c = _map(fill=Cls.GRASS)
    yy, xx = np.mgrid[:200, :200]
    disc = (yy - 100) ** 2 + (xx - 100) ** 2 <= 10**2  # 1 m radius at (10.05, 10.05) m
    c[disc] = Cls.TREE
    cfg = SceneConfig(canopy_margin=(2.0, 2.0), trunk_radius=0.2)
    s = build_scene(SemanticMap(c), cfg, seed=5)
    trunk = (s.solid_top > s.ground_z) & (c == Cls.TREE)  # the lawn has tufts of blades
    rows, cols = np.nonzero(trunk)
    assert trunk[100, 100]
    assert np.hypot(rows - 100, cols - 100).max() <= 2.0  # trunk core only
    top_trunk = s.solid_top[100, 100]
    assert s.canopy_bottom[100, 100] < top_trunk < s.canopy_top[100, 100]
    crown = s.canopy_top > s.canopy_bottom
    r = np.hypot(yy - 100, xx - 100) * 0.1
    assert crown[disc].all() and crown[r <= 3.0].all() and not crown[r >= 3.2].any()
    assert 2.0 <= s.canopy_bottom[100, 100] <= 3.5 and 5.0 <= s.canopy_top[100, 100] <= 9.0
    # flat bottom (above the ground, which the lawn roughens), dome top
    assert np.ptp((s.canopy_bottom - s.ground_z)[crown]) < 1e-5
    assert s.canopy_top[100, 100] == s.canopy_top[crown].max()
    assert s.canopy_top[100, 128] < s.canopy_top[100, 110]
    assert np.all(s.canopy_top[~crown] == 0) and np.all(s.canopy_bottom[~crown] == 0)


def test_two_trees_get_two_trunks():
    c = _map(fill=Cls.GRASS)
    yy, xx = np.mgrid[:200, :200]
    for q in (60, 140):
        c[(yy - 100) ** 2 + (xx - q) ** 2 <= 8**2] = Cls.TREE
    s = build_scene(SemanticMap(c), SceneConfig(), seed=2)
    trunk = (s.solid_top > s.ground_z) & (c == Cls.TREE)  # the lawn has tufts of blades
    assert trunk[100, 60] and trunk[100, 140] and not trunk[100, 100]


@pytest.mark.parametrize("spacing, trunks", [(2.0, 2), (4.0, 1)])
def test_touching_trees_split_by_spacing(spacing, trunks):
    c = _map(fill=Cls.GRASS)
    yy, xx = np.mgrid[:200, :200]
    for q, r in ((92, 10), (108, 8)):  # 1 m and 0.8 m discs 1.6 m apart: one TREE component
        c[(yy - 100) ** 2 + (xx - q) ** 2 <= r**2] = Cls.TREE
    s = build_scene(SemanticMap(c), SceneConfig(tree_spacing=spacing), seed=2)
    trunk = ((s.solid_top > s.ground_z) & (c == Cls.TREE))[100]  # the lawn has blade tufts
    assert np.count_nonzero(np.diff(trunk.astype(int)) == 1) == trunks


def test_ground_reflectivity_follows_materials():
    c = _map(100, 400)
    c[:, 100:200] = Cls.ROAD
    c[:, 200:300] = Cls.GRASS
    c[:, 300:] = Cls.WATER
    s = build_scene(SemanticMap(c), SceneConfig(), seed=0)
    walk, road = s.ground_refl[:, :100].mean(), s.ground_refl[:, 100:200].mean()
    grass, water = s.ground_refl[:, 200:300].mean(), s.ground_refl[:, 300:].mean()
    assert water < road < grass < walk
    assert s.ground_refl[:, 200:300].std() > 3  # grass is textured


def test_block_max_is_highest_surface_per_block():
    c = _map(50, 70)
    c[3, 40] = Cls.BUILDING
    s = build_scene(SemanticMap(c), SceneConfig(block=16, building_height=(7, 7)), seed=0)
    assert s.block_max.shape == (4, 5)
    assert s.block_max[0, 2] == pytest.approx(7.0)
    assert np.count_nonzero(s.block_max) == 1
    assert s.max_height == pytest.approx(7.0)


def test_build_is_deterministic_per_seed():
    c = _map()
    c[10:40, 10:50] = Cls.BUILDING
    c[100:110, 100:110] = Cls.TREE
    m = SemanticMap(c)
    a, b, d = build_scene(m, seed=7), build_scene(m, seed=7), build_scene(m, seed=8)
    for name in ("solid_top", "canopy_top", "ground_refl", "canopy_refl"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.solid_top, d.solid_top)


def test_scene_keeps_map_geometry_and_ground_lookup():
    c = _map(20, 30)
    c[5, 7] = Cls.CURB
    s = build_scene(SemanticMap(c, resolution=0.5, origin=(10.0, -4.0)), seed=0)
    assert s.resolution == 0.5 and s.origin == (10.0, -4.0)
    z = s.ground_at(np.array([[10.0 + 7.2 * 0.5, -4.0 + 5.5 * 0.5], [0.0, 0.0]]))
    assert z[0] == pytest.approx(0.12) and z[1] == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"building_height": (20.0, 6.0)},
        {"bush_height": (0.0, 1.0)},
        {"canopy_bottom": (2.0, 6.0), "canopy_top": (5.0, 9.0)},
        {"canopy_margin": (-1.0, 2.0)},
        {"curb_height": -0.1},
        {"trunk_top_frac": 1.5},
        {"block": 0},
        {"refl_road": (300.0, 3.0)},
        {"refl_person": -1.0},
    ],
)
def test_scene_config_rejects_bad_values(kwargs):
    with pytest.raises(ConfigError):
        SceneConfig(**kwargs)


def test_scene_rejects_mismatched_layers():
    z = np.zeros((4, 5))
    with pytest.raises(ValueError, match="canopy_top"):
        Scene(z, z, z, np.zeros((4, 6)), z, z, z)
