import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mtgnav.geometry import average_hausdorff, pairwise_hausdorff
from mtgnav.metrics import (
    all_covered,
    coverage_rate,
    densify,
    diversity,
    evaluate_batch,
    min_final_displacement,
    non_traversable,
)
from mtgnav.world.classes import NUM_CLASSES, Cls
from mtgnav.world.grid import SemanticMap


def line(y=0.0, n=16, length=16.0):
    x = length * np.arange(1, n + 1) / n
    return np.stack([x, np.full(n, y)], axis=-1)


# ---------------------------------------------------------------- Hausdorff, coverage, diversity


def test_identical_paths_distance_zero_coverage_one():
    p = line(0.3)[None]
    assert average_hausdorff(p[0], p[0]) == 0.0
    assert coverage_rate(p, p) == 1.0


def test_parallel_lines_one_metre_apart():
    a, b = line(0.0), line(1.0)
    assert average_hausdorff(a, b) == 1.0  # waypoint level: exactly 1
    assert coverage_rate(a[None], b[None]) == pytest.approx(math.exp(-1.0), abs=1e-12)


def test_hausdorff_hand_case_is_asymmetric_average():
    # a -> b: (0 + 1) / 2; b -> a: 0; d_h = (0.5 + 0) / 2.
    assert average_hausdorff([[0.0, 0.0], [1.0, 0.0]], [[0.0, 0.0]]) == 0.25


def test_coverage_takes_nearest_generated_and_masks_padding():
    gt = np.stack([line(0.0), line(2.0), line(50.0)])  # last one is padding
    gen = np.stack([line(0.0), line(3.0), line(-10.0)])
    mask = np.array([True, True, False])
    expected = (math.exp(0.0) + math.exp(-1.0)) / 2
    assert coverage_rate(gt, gen, mask) == pytest.approx(expected)
    assert all_covered(gt, gen, mask, threshold=1.0) == 1.0
    assert all_covered(gt, gen, mask, threshold=0.5) == 0.0
    assert min_final_displacement(gt, gen, mask) == pytest.approx(0.5)


def test_undefined_without_ground_truth():
    gen = line()[None]
    empty = np.zeros((0, 16, 2))
    assert np.isnan(coverage_rate(empty, gen))
    assert np.isnan(all_covered(empty, gen))
    assert np.isnan(min_final_displacement(empty, gen))
    assert np.isnan(diversity(gen))


def test_diversity_averages_ordered_pairs():
    # Pairwise d_h: 1, 3, 2; over the 6 ordered pairs the mean is 2 (the paper's 1/N^2: 4/3).
    paths = np.stack([line(0.0), line(1.0), line(3.0)])
    assert diversity(paths) == pytest.approx(2.0)
    assert diversity(np.repeat(line()[None], 5, axis=0)) == 0.0
    assert diversity(paths, np.array([True, True, False])) == pytest.approx(1.0)


def test_pairwise_broadcasts_over_batch():
    a = np.random.default_rng(0).normal(size=(3, 4, 16, 2))
    b = np.random.default_rng(1).normal(size=(3, 5, 16, 2))
    d = pairwise_hausdorff(a, b)
    assert d.shape == (3, 4, 5)
    assert d[2, 1, 3] == pytest.approx(average_hausdorff(a[2, 1], b[2, 3]))


# ---------------------------------------------------------------- hand-worked cases


def test_hausdorff_of_a_3_4_5_case_worked_by_hand():
    a = [[0.0, 0.0], [3.0, 4.0]]
    b = [[0.0, 0.0], [0.0, 4.0], [6.0, 8.0]]
    # a -> b: (0,0) meets (0,0): 0; (3,4) is 5, 3 and 5 from b's points: 3. Mean 1.5.
    # b -> a: (0,0): 0; (0,4) is 4 and 3 from a's points: 3; (6,8) is 10 and 5: 5. Mean 8/3.
    assert average_hausdorff(a, b) == pytest.approx((1.5 + 8.0 / 3.0) / 2.0, abs=1e-12)


def test_coverage_of_two_offset_sets_worked_by_hand():
    gt = np.stack([line(0.0), line(4.0)])
    gen = np.stack([line(1.0), line(2.5), line(-7.0)])
    # gt y=0: nearest gen y=1 at 1 m; gt y=4: nearest y=2.5 at 1.5 m.
    assert coverage_rate(gt, gen) == pytest.approx((math.exp(-1.0) + math.exp(-1.5)) / 2)
    # with the y=2.5 path gone, gt y=4 is 3 m from y=1
    assert coverage_rate(gt, gen[[0, 2]]) == pytest.approx((math.exp(-1.0) + math.exp(-3.0)) / 2)


def test_diversity_of_crossing_paths_worked_by_hand():
    east = np.array([[1.0, 0.0], [2.0, 0.0]])
    north = np.array([[0.0, 1.0], [0.0, 2.0]])
    # east -> north: (1,0) is sqrt 2 and sqrt 5 away: sqrt 2; (2,0) is sqrt 5 and sqrt 8: sqrt 5;
    # the mirror image gives the same, so d_h = (sqrt 2 + sqrt 5) / 2.
    d = (math.sqrt(2.0) + math.sqrt(5.0)) / 2
    assert diversity(np.stack([east, north])) == pytest.approx(d, abs=1e-12)
    # {east, north, east}: ordered pairs 2 x (d, 0, d) -> mean 2d / 3
    assert diversity(np.stack([east, north, east])) == pytest.approx(2 * d / 3, abs=1e-12)


def grass_patch_world() -> SemanticMap:
    """20 m x 20 m sidewalk, grass on x in [4, 6), y in [12, 20) (map frame), 0.1 m cells."""
    cls = np.full((200, 200), int(Cls.SIDEWALK), np.uint8)
    cls[120:200, 40:60] = int(Cls.GRASS)
    return SemanticMap(cls, 0.1, (0.0, 0.0))


def test_non_traversable_rate_of_an_l_shaped_path_worked_by_hand():
    # The robot at (2, 10) faces east. The L path runs 3.5 m forward to (5.5, 10) in the map,
    # then 8 m left (north) to (5.5, 18), inside the grass patch from y = 12 on.
    pose = np.array([2.0, 10.0, 0.0])
    l_path = np.array([[1.0, 0.0], [2.0, 0.0], [3.5, 0.0], [3.5, 4.0], [3.5, 8.0]])
    # forward leg 3.5 m on sidewalk; left leg 8 m, of which y in [12, 18] (6 m) on grass
    straight_path = np.array([[1.0, -2.0], [2.0, -2.0], [3.0, -2.0], [3.5, -2.0], [4.0, -2.0]])
    trajs = np.stack([l_path, straight_path])
    nt = non_traversable(trajs, pose, grass_patch_world(), "sidewalk", step=0.01)
    share_l = 6.0 / (3.5 + 8.0)
    assert nt.rate == pytest.approx((share_l + 0.0) / 2, abs=2e-3)
    assert nt.length == pytest.approx(3.5 + 8.0 + math.hypot(1.0, 2.0) + 3.0, abs=1e-9)
    assert nt.class_length[int(Cls.GRASS)] == pytest.approx(6.0, abs=0.02)
    assert nt.class_length.sum() == pytest.approx(6.0, abs=0.02)
    # grass is ground an off-road robot drives on
    assert non_traversable(trajs, pose, grass_patch_world(), "offroad", step=0.01).rate == 0.0


# ---------------------------------------------------------------- densify


def test_densify_spacing_and_origin():
    p = np.array([[1.0, 0.0], [1.0, 2.0]])
    d = densify(p, step=0.1)
    assert d.shape == (40, 2)  # 2 segments x ceil(2.0 / 0.1) samples
    assert np.allclose(d[0], [0.025, 0.0])  # centre of the first of 20 pieces of 1 m
    gaps = np.hypot(*np.diff(d, axis=0).T)
    assert gaps.max() <= 0.1 + 1e-12
    assert densify(p, 0.1, include_origin=False).shape == (20, 2)
    with pytest.raises(ValueError, match="at least 2 points"):
        densify(p[:1], include_origin=False)


# ---------------------------------------------------------------- non-traversable


def band_world() -> SemanticMap:
    """40 m x 40 m sidewalk, building band y in [11, 15) (map frame), 0.1 m cells."""
    cls = np.full((400, 400), int(Cls.SIDEWALK), np.uint8)
    cls[110:150] = int(Cls.BUILDING)
    return SemanticMap(cls, 0.1, (0.0, 0.0))


NORTH = np.array([20.0, 5.0, np.pi / 2])  # robot at (20, 5) facing north: band at x in [6, 10)


def test_straight_path_over_a_building_band():
    nt = non_traversable(line()[None], NORTH, band_world(), "sidewalk")
    assert nt.rate == pytest.approx(0.25, abs=0.01)  # 4 m of 16 m
    assert nt.length == pytest.approx(16.0)
    assert nt.class_share[int(Cls.BUILDING)] == pytest.approx(1.0)
    assert nt.class_length.shape == (NUM_CLASSES,)


def test_rate_is_mean_over_paths_not_pooled():
    short = line(length=5.0)  # ends before the band
    nt = non_traversable(np.stack([line(), short]), NORTH, band_world(), "sidewalk")
    assert nt.rate == pytest.approx(0.125, abs=0.01)  # pooled would be 4 / 21 = 0.19


def test_off_map_counts_as_unknown():
    pose = np.array([20.0, 30.0, np.pi / 2])  # 10 m from the top edge
    nt = non_traversable(line()[None], pose, band_world(), "sidewalk")
    assert nt.rate == pytest.approx(6.0 / 16.0, abs=0.01)
    assert nt.class_share[int(Cls.UNKNOWN)] == pytest.approx(1.0)


def test_non_traversable_batches_like_single_frames():
    rng = np.random.default_rng(3)
    trajs = np.cumsum(rng.normal(0.6, 0.5, size=(4, 3, 16, 2)), axis=-2)
    poses = np.column_stack([rng.uniform(5, 35, 4), rng.uniform(0, 20, 4), rng.uniform(-3, 3, 4)])
    world = band_world()
    batch = non_traversable(trajs, poses, world, "sidewalk")
    assert batch.rate.shape == (4,) and batch.class_length.shape == (4, NUM_CLASSES)
    for b in range(4):
        # Samples per segment follow the longest segment of the call: densities differ slightly.
        one = non_traversable(trajs[b], poses[b], world, "sidewalk")
        assert batch.rate[b] == pytest.approx(one.rate, abs=5e-3)
        assert np.allclose(batch.class_length[b], one.class_length, atol=0.1)


def test_evaluate_batch_matches_the_single_metrics():
    world = band_world()
    gen = np.stack([np.stack([line(0.0), line(2.0)]), np.stack([line(1.0), line(-1.0)])])
    gt = np.stack([np.stack([line(0.5), line(9.0)]), np.stack([line(1.0), line(0.0)])])
    mask = np.array([[True, False], [True, True]])
    poses = np.stack([NORTH, NORTH])
    m = evaluate_batch(gen, gt, mask, poses, world, "sidewalk", chunk=1)
    for b in range(2):
        assert m["coverage"][b] == pytest.approx(coverage_rate(gt[b], gen[b], mask[b]))
        assert m["diversity"][b] == pytest.approx(diversity(gen[b]))
        assert m["min_fde"][b] == pytest.approx(min_final_displacement(gt[b], gen[b], mask[b]))
    assert m["non_traversable"] == pytest.approx([0.25, 0.25], abs=0.01)
    assert m["class_length"].shape == (2, NUM_CLASSES)


# ---------------------------------------------------------------- properties

coords = st.floats(-20, 20, allow_nan=False, width=32)
point_sets = arrays(np.float64, st.tuples(st.integers(1, 8), st.just(2)), elements=coords)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(point_sets, point_sets)
def test_hausdorff_symmetric_and_non_negative(a, b):
    d = average_hausdorff(a, b)
    assert d >= 0
    assert d == pytest.approx(average_hausdorff(b, a), abs=1e-12)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(point_sets, st.randoms(use_true_random=False))
def test_hausdorff_zero_iff_same_set(a, rnd):
    perm = list(range(len(a)))
    rnd.shuffle(perm)
    assert average_hausdorff(a, a[perm]) == 0.0
    moved = a.copy()
    moved[0] += 0.5
    same_set = set(map(tuple, a)) == set(map(tuple, moved))  # e.g. duplicated points
    assert (average_hausdorff(a, moved) == 0.0) == same_set


paths = arrays(np.float64, st.tuples(st.integers(1, 4), st.just(6), st.just(2)), elements=coords)


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(paths, paths, st.floats(0, 40), st.floats(0, 40), st.floats(-4, 4))
def test_rates_lie_in_unit_interval(gt, gen, x, y, yaw):
    world = band_world()
    for r in (
        coverage_rate(gt, gen),
        all_covered(gt, gen),
        non_traversable(gen, np.array([x, y, yaw]), world, "sidewalk", step=0.2).rate,
    ):
        assert 0.0 <= float(r) <= 1.0


def test_iou_region_is_within_15_m_ahead():
    from mtgnav.metrics import iou_region
    from mtgnav.world.localgrid import LocalGridConfig

    frame = LocalGridConfig((-10.0, 30.0), (-20.0, 20.0), 1.0).frame
    region = iou_region(frame)
    xy = frame.centres()
    assert region[xy[..., 0] < 0].sum() == 0
    assert not region[np.hypot(xy[..., 0], xy[..., 1]) > 15.0].any()
    # half a disc of 15 m in 1 m cells: about pi 15^2 / 2 cells
    assert abs(region.sum() - math.pi * 15**2 / 2) < 20


def test_traversable_iou_counts_a_hand_case():
    from mtgnav.metrics import pooled_iou, traversable_iou_counts

    pred = np.array([[1, 1, 0], [0, 1, 0]], bool)
    true = np.array([[1, 0, 0], [0, 1, 1]], bool)
    region = np.array([[1, 1, 1], [1, 1, 0]], bool)  # the last cell is not counted
    inter, union = traversable_iou_counts(pred, true, region)
    assert (inter, union) == (2, 3)
    # a frame predicting exactly the wrong cells: nothing shared, 3 + 2 counted cells
    i2, u2 = traversable_iou_counts(~true, true, region)
    assert (i2, u2) == (0, 5)
    # frames pool by cells: (2 + 0) / (3 + 5), not the mean of 2/3 and 0
    assert pooled_iou(np.array([inter, i2]), np.array([union, u2])) == pytest.approx(2 / 8)
    assert math.isnan(pooled_iou(np.array([0]), np.array([0])))
