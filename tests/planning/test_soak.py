"""Soak test of the robot side: a ``Planner`` driven cycle after cycle of simulated time, with
faults injected, must answer only as documented, emit only finite numbers, plan again as soon
as its input allows, and keep its memory flat.

One cycle is one lidar sweep (10 Hz, ``LIDAR_PERIOD``): two odometry readings (20 Hz), one
cloud of a scene (flat ground and a block ahead on the left), then ``plan(goal, now)``. Stamps
carry +-2 ms of jitter. The same block of ``BLOCK`` cycles repeats, each fault in it followed
by clean cycles; the planner's answer to each:

=======================  =====================================  ================================
fault                    injected                               the planner's answer
=======================  =====================================  ================================
dropped scans            1, then 3 sweeps in a row not given    plans on while every history
                                                                slot still has a sweep within
                                                                its tolerance, else
                                                                HistoryError "too_short"
duplicated scan          a sweep given twice, an old one        the copy: HistoryError
                         delivered again late                   "out_of_order" from add_scan,
                                                                not stored; plans go on
lidar outage             no sweeps for 2 s                      plans from the last sweeps for
                                                                ``max_scan_age`` (1 s), then
                                                                "stale"; "too_short" until the
                                                                history has its n_scans sweeps
                                                                again (2/3 s after the return)
clock jump forward       every stamp 60 s later from then on    "too_short" until the history
                                                                refills (everything older is
                                                                out of the window)
clock jump back          every stamp 60 s earlier               both streams' histories are
                                                                cleared (the ``clock_jump``
                                                                warning), "too_short" until
                                                                they refill
small jump back          every stamp 0.5 s earlier (less than   stamps not after the newest are
                         ``clock_jump``: a reordering?)         refused ("out_of_order") until
                                                                the clock passes it again
NaN burst                5 clouds with 50% NaN points, then     NaN points are no returns: plans
                         one all NaN                            on; the all-NaN cloud:
                                                                PointCloudError from add_scan,
                                                                as a dropped sweep
NaN odometry             0.25 s of readings with v = NaN        HistoryError "out_of_order" from
                                                                add_odometry, not stored; the
                                                                interpolation spans the gap
odometry stall           for 1 s the driver resends its last    HistoryError "out_of_order" from
                         reading (same stamp)                   add_odometry; "stale" once the
                                                                newest reading is
                                                                ``odometry_gap`` older than the
                                                                newest sweep; plans at once
                                                                when readings resume
empty cloud              a cloud of 0 points                    PointCloudError from add_scan,
                                                                as a dropped sweep
huge cloud               one cloud of 2 million points          binned like any other; plans on
=======================  =====================================  ================================

What is checked, every cycle:

- ``add_scan`` / ``add_odometry`` refuse exactly the inputs predicted (a bad cloud:
  PointCloudError; a stamp not after the newest on its stream, or a non-finite reading:
  HistoryError "out_of_order") and nothing else; ``plan`` returns a Plan with a status of
  ``STATUSES`` or raises HistoryError with a documented status, nothing else.
- Every number of a Plan is finite and its JSON strict.
- Recovery: the planner plans in every cycle whose model window is whole (a sweep within the
  tolerance of each history slot, odometry back to the oldest velocity time and up to within
  ``odometry_gap`` of the newest sweep, all since the last clock reset, the newest sweep not
  stale), worked out here from the inputs accepted. A fault ends when the window no longer
  holds any of its inputs; the planner then plans in that very cycle, well within one scan
  period, so no fault leaves state behind.
- Memory: the history stays bounded; in the long run the process's resident memory grows by
  less than 5 MB from the end of the first block (the warm-up) to the end.

The Navigator (``planning.navigator``) gets the same inputs (``NavSoak``), its commands
moving the robot: ``step`` must never raise, answer a navigator status (never "stuck" in the
open), emit finite numbers only, and plan at its cadence whenever the window is whole.

``test_soak_short`` and ``test_soak_short_navigator`` run one block in CI (a 200,000-point
cloud for the huge one); ``test_soak_long`` (marked ``slow``, not in the default run:
``pytest -m slow tests/planning/test_soak.py``) runs 100,000 cycles (``MTGNAV_SOAK_CYCLES``),
about 2.8 h of simulated time, through the classical ``straight`` generator, the shipped
``mtg`` through ONNX Runtime, and the Navigator around the latter.
"""

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np
import pytest

from mtgnav.planning import STATUSES, HistoryError, Plan, Planner
from mtgnav.planning.navigator import STATUSES as NAV_STATUSES
from mtgnav.planning.navigator import Navigator
from mtgnav.sensors.pointcloud import PointCloudError
from mtgnav.sensors.synthetic import box_observation

LIDAR_PERIOD = 0.1  # [s] one cycle
JITTER = 0.002  # [s] stamp jitter, either way
GOAL = (10.0, 0.0)  # robot frame
NAV_GOAL = (1e5, 0.0)  # map frame, far ahead of the navigator's robot
HISTORY_STATUSES = ("too_short", "stale", "out_of_order")
BLOCK = 200  # cycles of the fault schedule, repeated
# Fault schedule within a block: cycle offset -> fault.
SCHEDULE = {
    30: "drop",
    **{c: "drop" for c in (40, 41, 42)},
    50: "duplicate",
    51: "late",
    **{c: "outage" for c in range(60, 80)},
    95: "jump_forward",
    110: "jump_back",
    125: "jump_back_small",
    **{c: "nan_half" for c in range(140, 145)},
    145: "nan_all",
    **{c: "odom_nan" for c in range(150, 153)},
    **{c: "odom_stall" for c in range(160, 170)},
    180: "empty",
    190: "huge",
}
CLOCK_STEP = {"jump_forward": 60.0, "jump_back": -60.0, "jump_back_small": -0.5}
MARGIN = 0.005  # [s] the window check is this much stricter than the history's


def scene_cloud(sensor) -> np.ndarray:
    """The newest sweep of flat ground and a block ahead on the left, (N, 4) float32 x, y, z
    [m] and intensity, as a driver gives it."""
    obs = box_observation([(6.0, 7.0, 1.5, 4.0, 2.0)], sensor=sensor)
    ranges, valid = obs.ranges[-1], obs.ranges[-1] > 0
    xyz = obs.geometry.directions()[valid] * ranges[valid, None]
    return np.column_stack([xyz, obs.intensity[-1][valid]]).astype(np.float32)


def fault_clouds(cloud: np.ndarray, huge: int, rng) -> dict[str, np.ndarray]:
    """The clouds the schedule gives: the scene, half NaN, all NaN, empty, ``huge`` points
    (the scene's points repeated with 1 mm of noise)."""
    half = cloud.copy()
    half[rng.random(len(cloud)) < 0.5, :3] = np.nan
    big = cloud[rng.integers(0, len(cloud), huge)]
    big[:, :3] += rng.normal(0.0, 1e-3, (huge, 3)).astype(np.float32)
    return {
        "clean": cloud,
        "nan_half": half,
        "nan_all": np.full_like(cloud, np.nan),
        "empty": cloud[:0],
        "huge": big,
    }


def rss_bytes() -> int:
    """Resident memory of this process [bytes] (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def check_plan(plan: Plan) -> None:
    """Every number finite, a documented status, strict JSON."""
    assert plan.status in STATUSES
    arrays = [plan.trajectories, plan.raw_trajectories, plan.clear_length, plan.path_length]
    arrays += [a for a in (plan.confidence, plan.next_waypoint, plan.goal) if a is not None]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    assert plan.stamp is None or math.isfinite(plan.stamp)
    json.dumps(plan.to_json(), allow_nan=False)


@dataclass
class Stream:
    """One stream of the history as the test expects it: the newest accepted stamp [s] and the
    stamps accepted since the clock last changed (the only ones a window may use)."""

    newest: float | None = None
    stamps: list[float] = field(default_factory=list)

    def accepts(self, stamp: float, clock_jump: float) -> bool:
        """Whether the history takes ``stamp``: after its newest, or so far before it that the
        clock went back (then the history restarts from it)."""
        if self.newest is not None and stamp < self.newest - clock_jump:
            self.stamps = []  # the history restarts
        elif self.newest is not None and stamp <= self.newest:
            return False
        self.newest = stamp
        self.stamps = self.stamps[-200:] + [stamp]  # far more than any window needs
        return True

    def new_clock(self) -> None:
        """The clock jumped: nothing accepted before may count for a window any more."""
        self.stamps = []


class Soak:
    """Drives a planner through the fault schedule and checks every answer (module docstring)."""

    def __init__(self, planner: Planner, huge: int, seed: int = 0) -> None:
        self.planner = planner
        self.robot: Planner | Navigator = planner  # what the inputs are given to
        self.sensor = planner.sensor
        self.hcfg = planner.config.history
        self.rng = np.random.default_rng(seed)
        self.clouds = fault_clouds(scene_cloud(self.sensor), huge, self.rng)
        self.scans, self.odom = Stream(), Stream()
        self.offset = 0.0  # clock offset [s]
        self.last_odom: tuple[float, float, float] | None = None
        self.outcomes: dict[str, int] = {}
        self.scanned = False  # whether the newest cycle's sweep was accepted

    def stamp(self, t: float) -> float:
        return t + self.offset + self.rng.uniform(-JITTER, JITTER)

    def window_whole(self, now: float) -> bool:
        """Whether the history holds everything the model needs at ``now`` (module docstring),
        judged from the inputs accepted, a little stricter than the history itself."""
        if not self.scans.stamps or not self.odom.stamps:
            return False
        s, period, tol = (
            self.sensor.n_scans,
            self.sensor.scan_period,
            self.planner.history.tolerance,
        )
        scans = np.array(self.scans.stamps)
        t0 = scans[-1]
        if now - t0 > self.hcfg.max_scan_age - MARGIN:
            return False
        for i in range(s):
            if np.abs(scans - (t0 - i * period)).min() > tol - MARGIN:
                return False
        oldest = t0 - (self.sensor.n_velocities - 1) * self.sensor.velocity_period
        odom = self.odom.stamps
        return odom[0] <= oldest - MARGIN and odom[-1] >= t0 - self.hcfg.odometry_gap + MARGIN

    def velocity(self, t: float) -> tuple[float, float]:
        """The robot's (v [m/s], w [rad/s]) at sim time ``t``."""
        return 0.8 + 0.2 * math.sin(0.01 * t), 0.1 * math.cos(0.02 * t)

    def add_odometry(self, t: float, fault: str | None) -> None:
        if fault == "odom_stall" and self.last_odom is not None:
            reading = self.last_odom  # the driver resends its last reading
        else:
            v, w = self.velocity(t)
            reading = (math.nan if fault == "odom_nan" else v, w, self.stamp(t))
        finite = math.isfinite(reading[0])
        accepted = finite and self.odom.accepts(reading[2], self.hcfg.clock_jump)
        try:
            self.robot.add_odometry(*reading)
        except HistoryError as e:
            assert not accepted and e.status == "out_of_order", e
        else:
            assert accepted, f"odometry at {reading[2]:.3f} s accepted, expected refused"
            self.last_odom = reading

    def add_scan(self, t: float, fault: str | None) -> None:
        self.scanned = False
        if fault in ("drop", "outage"):
            return
        kind = fault if fault in self.clouds else "clean"
        stamp = self.stamp(t)
        if fault == "late":
            stamp = self.scans.stamps[-2]  # the sweep before last, delivered again (late)
        bad_cloud = kind in ("nan_all", "empty")
        accepted = not bad_cloud and self.scans.accepts(stamp, self.hcfg.clock_jump)
        try:
            self.robot.add_scan(self.clouds[kind], stamp)
        except PointCloudError:
            assert bad_cloud, f"cloud {kind!r} refused"
        except HistoryError as e:
            assert not accepted and e.status == "out_of_order", e
        else:
            assert accepted, f"scan at {stamp:.3f} s ({kind}) accepted, expected refused"
        self.scanned = accepted
        if fault == "duplicate":
            with pytest.raises(HistoryError, match="out_of_order"):
                self.robot.add_scan(self.clouds[kind], stamp)

    def cycle(self, c: int) -> None:
        """One lidar sweep's worth of input, then a plan, every answer checked."""
        fault = SCHEDULE.get(c % BLOCK)
        if fault in CLOCK_STEP:
            self.offset += CLOCK_STEP[fault]
            self.scans.new_clock()
            self.odom.new_clock()
        t = c * LIDAR_PERIOD
        self.add_odometry(t - LIDAR_PERIOD / 2, fault)
        self.add_odometry(t, fault)
        self.add_scan(t, fault)
        self.decide(c, fault, t + self.offset)

    def decide(self, c: int, fault: str | None, now: float) -> None:
        """Plan at ``now`` and check the answer."""
        whole = self.window_whole(now)
        try:
            plan = self.planner.plan(goal=GOAL, now=now)
        except HistoryError as e:
            assert e.status in HISTORY_STATUSES
            assert not whole, f"cycle {c} ({fault or 'clean'}): {e}"
            outcome = e.status
        else:
            check_plan(plan)
            outcome = plan.status
        self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1

    def run(self, start: int, stop: int) -> None:
        for c in range(start, stop):
            self.cycle(c)
        history = self.planner.history
        assert len(history._scans) <= 60 and len(history._odom) <= 120  # bounded


class NavSoak(Soak):
    """The same inputs through a ``Navigator`` whose commands move the robot: towards the
    command's next waypoint at the odometry's speed (capped by ``max_speed``), turned at once
    to a commanded heading; the goal lies far ahead. Checked every cycle: ``step`` raises
    nothing, its status is one of the navigator's, every number of the command is finite, it
    waits without a path while the newest sweep is older than ``max_scan_age`` (the soak
    found it driving on blind through a 2 s lidar outage); in a
    run of whole windows the navigator plans at least every ``every`` new sweeps (unless
    turning or yielding), and it never gets stuck in the open."""

    def __init__(self, planner: Planner, huge: int, seed: int = 0) -> None:
        super().__init__(planner, huge, seed)
        self.robot = self.nav = Navigator(planner)
        self.pose = np.zeros(3)
        self.speed = (0.0, 0.0)
        self.unplanned = 0  # whole cycles since the last plan

    def velocity(self, t: float) -> tuple[float, float]:
        return self.speed

    def decide(self, c: int, fault: str | None, now: float) -> None:
        whole = self.window_whole(now)
        cmd = self.nav.step(self.pose.copy(), now, NAV_GOAL)
        assert cmd.status in NAV_STATUSES and cmd.status != "stuck", (c, cmd.reason)
        numbers = [cmd.path, cmd.heading, cmd.max_speed, cmd.next_waypoint, cmd.target]
        assert all(np.all(np.isfinite(x)) for x in numbers if x is not None)
        if cmd.plan is not None:
            check_plan(cmd.plan)
        if self.scans.stamps and now - self.scans.stamps[-1] > self.hcfg.max_scan_age + MARGIN:
            assert cmd.status == "waiting" and len(cmd.path) == 0, f"cycle {c}: drives blind"
        waits = cmd.plan is None and cmd.status not in ("turning", "recovering", "yielding")
        self.unplanned = self.unplanned + 1 if whole and waits and self.scanned else 0
        assert self.unplanned <= self.nav.every, f"cycle {c}: no plan for {self.unplanned} cycles"
        self.outcomes[cmd.status] = self.outcomes.get(cmd.status, 0) + 1
        self.move(cmd)

    def move(self, cmd) -> None:
        """One lidar period of the robot obeying ``cmd``; sets the next odometry."""
        x, y, yaw = self.pose
        new_yaw, step = yaw, 0.0
        if cmd.heading is not None:
            new_yaw = cmd.heading
        elif cmd.next_waypoint is not None:
            dx, dy = cmd.next_waypoint - self.pose[:2]
            cap = 0.8 if cmd.max_speed is None else min(cmd.max_speed, 0.8)
            step = min(cap * LIDAR_PERIOD, math.hypot(dx, dy))
            new_yaw = math.atan2(dy, dx) if step > 0 else yaw
        turn = math.remainder(new_yaw - yaw, math.tau)
        self.pose = np.array([x + step * math.cos(new_yaw), y + step * math.sin(new_yaw), new_yaw])
        self.speed = (step / LIDAR_PERIOD, float(np.clip(turn / LIDAR_PERIOD, -15.0, 15.0)))


def test_soak_short():
    """One block of faults through the straight-line generator (a few seconds)."""
    soak = Soak(Planner("straight"), huge=200_000)
    soak.run(0, BLOCK + 30)  # and the first clean cycles of the next block
    assert soak.outcomes["ok"] > BLOCK // 2
    assert {"too_short", "stale"} <= set(soak.outcomes)


def test_clock_jump_back_restarts_the_history():
    """What the soak found: after the clock went back, every new stamp was refused as out of
    order until the clock caught up again, and the planner went on planning "ok" from the
    sweeps of before the jump for as long (60 s)."""
    soak = Soak(Planner("straight"), huge=10)
    soak.run(0, 20)
    now = 20 * LIDAR_PERIOD - 60.0
    with pytest.raises(HistoryError, match="stale: .* the clock went back"):
        soak.planner.plan(goal=GOAL, now=now)  # before any sweep on the new clock
    soak.offset = -60.0
    soak.scans.new_clock()
    soak.odom.new_clock()
    soak.add_odometry(20 * LIDAR_PERIOD, None)
    soak.add_scan(20 * LIDAR_PERIOD, None)
    with pytest.raises(HistoryError, match="too_short"):
        soak.planner.plan(goal=GOAL, now=now)
    assert any(w.startswith("clock_jump") for w in soak.planner.history._scans[-1][1].warnings)
    soak.run(21, 35)
    plan = soak.planner.plan(goal=GOAL, now=35 * LIDAR_PERIOD - 60.0)
    assert plan.status == "ok" and abs(plan.stamp - (34 * LIDAR_PERIOD - 60.0)) < 0.01


def test_soak_short_navigator():
    """The same block through the Navigator (the straight-line generator)."""
    soak = NavSoak(Planner("straight"), huge=200_000)
    soak.run(0, BLOCK + 30)
    assert soak.outcomes["driving"] > BLOCK // 2 and soak.pose[0] > 10.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["straight", "mtg-onnx", "navigator-mtg-onnx"])
def test_soak_long(name, record_property):
    """100,000 cycles with the faults of every block; memory flat after the first block (the
    growth and the outcomes are recorded: ``--junitxml``)."""
    cycles = int(os.environ.get("MTGNAV_SOAK_CYCLES", "100000"))
    if name.endswith("mtg-onnx"):
        planner = Planner.from_pretrained("mtg", backend="onnx")
    else:
        planner = Planner(name)
    soak = (NavSoak if name.startswith("navigator") else Soak)(planner, huge=2_000_000)
    soak.run(0, BLOCK)
    before = rss_bytes()
    soak.run(BLOCK, max(cycles, 2 * BLOCK))
    growth = rss_bytes() - before
    record_property("rss_growth_mb", round(growth / 2**20, 2))
    record_property("outcomes", json.dumps(soak.outcomes))
    assert growth < 5 * 2**20, f"resident memory grew by {growth / 2**20:.1f} MB"
