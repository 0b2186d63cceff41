"""GNSS: the receiver's error statistics and the fused estimate against odometry and raw fixes."""

import math

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.navigation.gnss import Gnss, GnssConfig, GnssLocalisation
from mtgnav.navigation.robot import MotionConfig, step


def test_fix_errors_have_the_configured_spread_and_a_slowly_drifting_bias():
    cfg = GnssConfig(rate_hz=5.0, noise_std=1.0, bias_std=2.0, bias_tau=60.0)
    gnss = Gnss(cfg, np.random.default_rng(0))
    t = np.arange(0.0, 6000.0, 0.2)
    err = np.array([gnss.fix(ti, np.zeros(2)) for ti in t])  # (N, 2)
    assert np.std(err, axis=0) == pytest.approx([math.sqrt(5.0)] * 2, rel=0.25)
    white = np.diff(err, axis=0)  # fix to fix: the white noise, the bias barely moves
    assert np.std(white, axis=0) == pytest.approx([math.sqrt(2.0)] * 2, rel=0.1)
    lag = round(60.0 / 0.2)  # the bias's autocorrelation at its correlation time is 1/e
    bias = err - np.mean(err, axis=0)
    rho = np.mean(bias[:-lag] * bias[lag:]) / np.mean(bias * bias) * 5.0 / 4.0
    assert rho == pytest.approx(math.exp(-1.0), abs=0.15)


def drive(seconds: float, seed: int):
    """A long drive (1.2 m/s, weaving): true poses, fused poses, dead reckoning from the true
    start, and the fixes, at every 10 Hz odometry tick."""
    rng = np.random.default_rng(seed)
    motion, dt = MotionConfig(), 1.0 / 30.0
    state = np.zeros(5)
    loc = GnssLocalisation()
    loc.reset(seed)
    executed, dr = (0.0, 0.0), np.zeros(3)
    true, fused, odo = [], [], []
    for k in range(round(seconds / dt)):
        t = k * dt
        if k % 3 == 0:
            v, w = np.asarray(executed) + rng.standard_normal(2) * np.asarray(motion.odom_noise)
            if k:
                dr = dr + np.array([v * math.cos(dr[2]) * 0.1, v * math.sin(dr[2]) * 0.1, w * 0.1])
            fused.append(loc.update(t, state[:3], v, w))
            true.append(state[:3].copy())
            odo.append(dr.copy())
        noise = rng.standard_normal(2) * np.asarray(motion.process_noise)
        state, *executed = step(state, 1.2, 0.15 * math.sin(0.02 * t), motion, dt, noise)
    return np.array(true), np.array(fused), np.array(odo), np.array(loc.fixes)


@pytest.fixture(scope="module")
def long_drive():
    return drive(900.0, seed=3)  # about 1 km


def test_fused_position_error_is_a_few_metres_and_beats_odometry_alone(long_drive):
    true, fused, odo, _ = long_drive
    e_fused = np.hypot(*(fused[:, :2] - true[:, :2]).T)
    e_odo = np.hypot(*(odo[:, :2] - true[:, :2]).T)
    last = slice(2 * len(true) // 3, None)  # the last third of the drive
    assert np.sqrt(np.mean(e_fused**2)) < 4.0 and np.max(e_fused) < 10.0
    assert np.sqrt(np.mean(e_fused[last] ** 2)) < 0.5 * np.sqrt(np.mean(e_odo[last] ** 2))
    yaw = np.angle(np.exp(1j * (fused[:, 2] - true[:, 2])))
    assert np.degrees(np.abs(yaw[len(yaw) // 10 :])).max() < 10.0


def test_fused_estimate_jitters_far_less_than_the_raw_fixes(long_drive):
    true, fused, _, fixes = long_drive
    idx = np.round(fixes[:, 0] / 0.1).astype(int)  # fixes come on odometry ticks
    e_fix = fixes[:, 1:] - true[idx, :2]
    e_fused = fused[idx, :2] - true[idx, :2]
    jitter_fix = np.sqrt(np.mean(np.sum(np.diff(e_fix, axis=0) ** 2, axis=1)))
    jitter_fused = np.sqrt(np.mean(np.sum(np.diff(e_fused, axis=0) ** 2, axis=1)))
    assert len(fixes) == pytest.approx(900.0 * 5.0, abs=2)
    assert jitter_fused < 0.1 * jitter_fix


def test_a_reset_repeats_the_run_and_another_seed_differs():
    a = drive(20.0, seed=5)[1]
    b = drive(20.0, seed=5)[1]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, drive(20.0, seed=6)[1])


@pytest.mark.parametrize("kw", [{"rate_hz": 0.0}, {"noise_std": -1.0}, {"bias_tau": 0.0},
                                {"odom_std": (0.1, 0.0)}])  # fmt: skip
def test_bad_settings_are_refused(kw):
    with pytest.raises(ConfigError, match="GnssConfig"):
        GnssConfig(**kw)
