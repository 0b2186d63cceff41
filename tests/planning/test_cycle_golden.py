"""The compiled planner cycle plans what the code before it planned: the same clouds and
odometry through today's planner give the golden's trajectories, clear lengths, blocked flags,
choices and statuses (``cycle_scenes``: a real room scan, simulated streets and campus scans,
a wall)."""

import numpy as np
import pytest
from cycle_scenes import FIELDS, GOLDEN, SCENES, flatten

GOLD = np.load(GOLDEN)


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_plans_equal_the_golden(scene):
    got = flatten(scene, SCENES[scene]())
    expected = sorted(k for k in GOLD.files if k.startswith(f"{scene}/"))
    assert sorted(got) == expected
    for key in expected:
        field = key.rsplit("/", 1)[1]
        if field in ("status", "chosen", "blocked"):
            np.testing.assert_array_equal(got[key], GOLD[key], err_msg=key)
        else:
            assert field in FIELDS + ("next_waypoint",)
            np.testing.assert_allclose(got[key], GOLD[key], rtol=0, atol=1e-6, err_msg=key)
