"""What tells grass from pavement in the simulated scans: the lawn's rough surface and tufts of
blades give its returns a height spread of a few cm, pavement's stays at the range noise; and
each world has its own materials, so a material's mean intensity differs across worlds."""

import numpy as np
import pytest

from mtgnav.sensors.lidar import Lidar
from mtgnav.spec import SensorSpec
from mtgnav.world.classes import Cls
from mtgnav.world.grid import SemanticMap
from mtgnav.world.scene import SceneConfig, build_scene


def _half_lawn() -> SemanticMap:
    """A 60 m x 60 m square: sidewalk for y < 30 m, grass above."""
    classes = np.full((600, 600), int(Cls.SIDEWALK), np.uint8)
    classes[300:] = Cls.GRASS
    return SemanticMap(classes, 0.1, (0.0, 0.0), "half-lawn")


def _returns(m: SemanticMap, scene_cfg: SceneConfig | None, seed: int):
    """Map-frame points (N, 3) and intensities (N,) of the returns of scans from the border
    between the two halves, with the class of the cell each point falls on (N,)."""
    scene = build_scene(m, scene_cfg, seed)
    lidar = Lidar(SensorSpec())
    geo = lidar.geometry
    pts, inten = [], []
    for k, x in enumerate((15.0, 30.0, 45.0)):
        scan = lidar.scan(scene, np.array([x, 30.0, 0.0]), None, np.random.default_rng(k))
        r = scan.ranges.astype(np.float64)
        el = geo.elevations[:, None]
        az = geo.azimuths[None, :]
        keep = r > 0
        xyz = np.stack(
            [
                x + r * np.cos(el) * np.cos(az),
                30.0 + r * np.cos(el) * np.sin(az),
                0.6 + r * np.sin(el) + 0 * az,
            ],  # fmt: skip
            axis=-1,
        )
        pts.append(xyz[keep])
        inten.append(scan.intensity[keep])
    pts, inten = np.concatenate(pts), np.concatenate(inten)
    rc = m.frame.world_to_cell(pts[:, :2])
    ok = m.frame.contains(rc)
    cls = np.full(len(pts), -1)
    cls[ok] = m.classes[rc[ok, 0], rc[ok, 1]]
    return pts, inten, cls


def test_grass_returns_spread_a_few_cm_in_height_and_pavement_much_less():
    pts, _, cls = _returns(_half_lawn(), None, 0)
    z = pts[:, 2]
    grass, pavement = z[cls == Cls.GRASS], z[cls == Cls.SIDEWALK]
    assert len(grass) > 1000 and len(pavement) > 1000
    assert 0.015 <= grass.std() <= 0.08  # a few cm: the rough lawn and its tufts of blades
    assert pavement.std() < 0.6 * grass.std()
    # tufts: a sparse share of grass returns stands well above the lawn surface
    tall = np.mean(grass > np.median(grass) + 0.06)
    assert 0.002 < tall < 0.2


def test_flat_grass_config_gives_grass_the_spread_of_pavement():
    flat = SceneConfig(grass_roughness=0.0, blade_density=0.0)
    pts, _, cls = _returns(_half_lawn(), flat, 0)
    z = pts[:, 2]
    assert z[cls == Cls.GRASS].std() == pytest.approx(z[cls == Cls.SIDEWALK].std(), rel=0.5)


def test_a_materials_mean_intensity_differs_across_worlds():
    m = _half_lawn()
    means = []
    for seed in range(6):
        _, inten, cls = _returns(m, None, seed)
        means.append(inten[cls == Cls.SIDEWALK].astype(np.float64).mean())
    means = np.array(means)
    # within a world the mean of thousands of returns is known to well under 1 unit
    assert means.std() > 3.0
    same = [_returns(m, SceneConfig(refl_world_spread=0.0), s)[1:] for s in range(3)]
    fixed = np.array([i[c == Cls.SIDEWALK].astype(np.float64).mean() for i, c in same])
    assert fixed.std() < 1.0


def test_per_world_materials_keep_each_world_reproducible():
    cfg = SceneConfig()
    a = cfg.for_world(np.random.default_rng(3))
    b = cfg.for_world(np.random.default_rng(3))
    assert a == b and a.refl_sidewalk != cfg.refl_sidewalk
    assert a.refl_sidewalk[1] / a.refl_sidewalk[0] == pytest.approx(
        cfg.refl_sidewalk[1] / cfg.refl_sidewalk[0]
    )
