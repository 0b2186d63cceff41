"""The view rule: ground truth covers the directions ahead of the robot, in its field of view."""

import numpy as np

from mtgnav.groundtruth import view_mask
from mtgnav.spec import TaskSpec

TASK = TaskSpec()  # 120 degree field of view


def polyline(*pts, n=16):
    """A (n, 2) path through ``pts`` (robot frame [m]), resampled evenly by index."""
    pts = np.array(pts, dtype=np.float64)
    t = np.linspace(0, 1, n)
    s = np.linspace(0, 1, len(pts))
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=-1)


def rule(*paths, slack=0.3, end_slack=5.0):
    return view_mask(np.stack(paths), TASK, slack, end_slack).tolist()


def test_straight_and_diagonal_paths_in_view_are_kept():
    ahead = polyline((1, 0), (15, 0))
    left_edge = polyline((0.5, 0.8), (7.5, 13.0))  # ends at 60 degrees
    assert rule(ahead, left_edge) == [True, True]


def test_a_path_that_turns_around_behind_the_robot_is_dropped():
    u_turn = polyline((0.5, 0.5), (-3, 2), (-3, 8), (5, 12))  # ends ahead, in view
    assert rule(u_turn) == [False]


def test_a_sideways_start_within_the_slack_is_kept():
    side = polyline((-0.2, 1.0), (0, 5), (8, 10))
    assert rule(side, slack=0.3) == [True]
    assert rule(side, slack=0.1) == [False]


def test_a_path_ending_outside_the_view_is_dropped_unless_within_end_slack():
    sharp_left = polyline((1, 0), (5, 0), (5, 10))  # ends at atan2(10, 5) = 63.4 degrees
    assert rule(sharp_left, end_slack=5.0) == [True]
    assert rule(sharp_left, end_slack=0.0) == [False]
    round_the_corner = polyline((1, 0), (3, 0), (3, 12))  # 76 degrees: out of view
    assert rule(round_the_corner) == [False]


def test_bending_out_of_view_and_back_is_kept():
    # Round a building corner: out to 80 degrees at 4 m, back to end at 30 degrees.
    detour = polyline((1, 0), (1, 4), (10, 6))
    assert rule(detour) == [True]


def test_no_paths_give_an_empty_mask():
    assert view_mask(np.zeros((0, 16, 2)), TASK, 0.3, 5.0).shape == (0,)
