"""Areas of a user's map: guard bands keep every split's frames and paths out of the others."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.data.areas import AREA_MARGIN, area_layout, area_specs
from mtgnav.data.builder import build_dataset
from mtgnav.data.dataset import MTGDataset
from mtgnav.data.format import read_manifest
from mtgnav.world.campus import generate_campus
from mtgnav.world.grid import to_map_frame
from mtgnav.world.io import save_semantic_map


def box_distance(a, b) -> float:
    """Euclidean distance [m] between boxes (xmin, ymin, xmax, ymax); 0 if they touch."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return float(np.hypot(dx, dy))


def inside(xy: np.ndarray, box) -> np.ndarray:
    return (
        (xy[..., 0] >= box[0])
        & (xy[..., 0] < box[2])
        & (xy[..., 1] >= box[1])
        & (xy[..., 1] < box[3])
    )


def test_three_areas_on_a_long_map_are_strips_with_20m_bands():
    # 100 m x 40 m at 0.5 m, bands of 20 m: (100 - 2 x 20) / 3 = 20 m per strip.
    boxes = area_layout((0.0, 100.0, 0.0, 40.0), 0.5, 3, 20.0)
    assert boxes == [(0.0, 0.0, 20.0, 40.0), (40.0, 0.0, 60.0, 40.0), (80.0, 0.0, 100.0, 40.0)]


def test_four_areas_on_a_square_map_are_two_by_two_blocks():
    # 2 x 2 beats 4 x 1 (areas of 40 m x 40 m against 10 m x 100 m); offset origin kept.
    boxes = area_layout((-50.0, 50.0, 10.0, 110.0), 0.1, 4, 20.0)
    assert boxes == [
        (-50.0, 10.0, -10.0, 50.0),
        (10.0, 10.0, 50.0, 50.0),
        (-50.0, 70.0, -10.0, 110.0),
        (10.0, 70.0, 50.0, 110.0),
    ]


def test_a_band_that_is_no_whole_number_of_cells_is_rounded_up():
    boxes = area_layout((0.0, 60.0, 0.0, 20.0), 0.5, 2, 15.2)  # 30.4 cells -> 31 (15.5 m)
    assert boxes == [(0.0, 0.0, 22.0, 20.0), (37.5, 0.0, 59.5, 20.0)]


@pytest.mark.parametrize("n", [1, 2, 5, 6, 10])
def test_every_two_areas_are_at_least_a_band_apart(n):
    boxes = area_layout((0.0, 200.0, 0.0, 200.0), 0.1, n, 20.0)
    assert len(boxes) == n
    for a, b in itertools.combinations(boxes, 2):
        assert box_distance(a, b) >= 20.0 - 1e-9
    for a in boxes:
        assert min(a[2] - a[0], a[3] - a[1]) >= 10.0  # room to drive


def test_too_many_areas_for_the_map_is_refused_with_what_fits():
    # 8 fit: 4 x 2 blocks of (100 - 3 x 20) / 4 = 10 m by (40 - 20) / 2 = 10 m.
    with pytest.raises(ConfigError, match=r"--areas 10: a 100 m x 40 m map .* it fits 8"):
        area_layout((0.0, 100.0, 0.0, 40.0), 0.5, 10, 20.0)


def test_no_frame_of_one_split_sees_paths_or_poses_of_another(tiny_config, tmp_path):
    cfg = tiny_config(frames_per_world=4)
    task = cfg.task
    world = generate_campus(cfg.campus, 11)
    map_path = tmp_path / "campus.yaml"
    save_semantic_map(world, map_path)
    specs = area_specs(str(map_path), world, 3, 0, {}, task)
    out = tmp_path / "ds"
    build_dataset(cfg, specs, out, workers=1, progress=False)
    man = read_manifest(out)
    area = {e["name"]: e["area"] for e in man["worlds"]}
    assert area == {s.name: list(s.area) for s in specs}
    for a, b in itertools.combinations(specs, 2):
        assert box_distance(a.area, b.area) >= task.horizon + AREA_MARGIN - 1e-9
    split_of = {name: k for k, names in man["splits"].items() for name in names}
    assert sorted(split_of.values()) == ["test", "train", "val"]
    ds = MTGDataset(out, "all")
    for shard, spec in zip(ds.shards, specs, strict=True):
        poses = shard.sample_pose  # (N, 3)
        assert len(poses) > 0 and inside(poses[:, :2], spec.area).all()  # drives in its area
        gt = np.concatenate([to_map_frame(shard.gt(i), poses[i]) for i in range(len(poses))])
        # The stored map is the area and its bands: no cell of another area.
        xmin, xmax, ymin, ymax = shard.world.extent
        for other in specs:
            if split_of[other.name] == split_of[spec.name]:
                continue
            assert not inside(gt, other.area).any()  # no waypoint in another split's area
            for p in poses:  # no pose within the horizon of another split's area
                assert box_distance((*p[:2], *p[:2]), other.area) > task.horizon
            assert not (
                (xmin < other.area[2] - 1e-9)
                and (other.area[0] + 1e-9 < xmax)
                and (ymin < other.area[3] - 1e-9)
                and (other.area[1] + 1e-9 < ymax)
            ), "the world kept cells of another area"
