"""The data drives are pinned: the shared vehicle reproduces the drives (poses and odometry)
recorded before it existed, and the robot settings the dataset id hashes are unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
from golden import GOLDEN, cases, fingerprint, robot_settings_id

RECORDED = json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(cases()))
def test_the_data_drive_reproduces_its_golden(name):
    got, want = fingerprint(*cases()[name]), RECORDED[name]
    assert (got["n_poses"], got["n_odom"]) == (want["n_poses"], want["n_odom"])
    np.testing.assert_allclose(got["poses"], want["poses"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["odom"], want["odom"], rtol=0, atol=1e-9)
    assert got["poses_sha256"] == want["poses_sha256"]
    assert got["odom_sha256"] == want["odom_sha256"]


def test_the_robot_settings_that_enter_the_dataset_id_are_unchanged():
    assert robot_settings_id() == RECORDED["robot_settings_id"]
