"""The robot-side Navigator as a specification: statuses and rules on fixed paths and empty
scans, with no simulator (poses are given as a robot would give them)."""

import math
import subprocess
import sys

import numpy as np
import pytest

from mtgnav.config import ConfigError
from mtgnav.generators.api import Generated
from mtgnav.planning import Planner
from mtgnav.planning.critics import CriticConfig
from mtgnav.planning.navigator import STATUSES, Navigator, NavigatorConfig
from mtgnav.sensors.scan import Scan
from mtgnav.spec import SensorSpec

SENSOR = SensorSpec(azimuth_resolution_deg=2.0)
GEO = SENSOR.geometry()
# Three 15 m paths of 16 waypoints: ahead, 45 degrees left, 45 degrees right.
BEARINGS = np.radians([0.0, 45.0, -45.0])
ENDS = 15.0 * np.stack([np.cos(BEARINGS), np.sin(BEARINGS)], axis=-1)
TRAJS = (np.linspace(1 / 16, 1, 16)[None, :, None] * ENDS[:, None, :]).astype(np.float32)


class Fixed:
    """A generator returning fixed paths; ``reset`` counts its calls."""

    name = "fixed"

    def __init__(self, trajs):
        self.trajs, self.resets = trajs, 0

    def generate(self, obs):
        return Generated(self.trajs)

    def reset(self):
        self.resets += 1


def empty_scan() -> Scan:
    """A scan of flat open ground: only the lowest ring returns, from the ground."""
    ranges = np.zeros(GEO.shape, np.float32)
    low = int(np.argmin(GEO.elevations))
    ranges[low] = SENSOR.mount_height / math.sin(-GEO.elevations[low])
    return Scan(ranges, np.full(GEO.shape, 10, np.uint8), GEO)


def navigator(trajs=TRAJS, **kw) -> Navigator:
    return Navigator(Planner(Fixed(trajs), sensor=SENSOR), NavigatorConfig(**kw))


def feed(nav: Navigator, pose, goal, t0: float, t1: float, route=None):
    """Scans at 3 Hz and odometry (standing) at 10 Hz from t0 to t1 [s], a step after each
    scan; returns the commands."""
    out = []
    for k in range(round(t0 * 30), round(t1 * 30)):
        t = k / 30
        if k % 3 == 0:
            nav.add_odometry(0.0, 0.0, t)
        if k % 10 == 0:
            nav.add_scan(empty_scan(), t)
            out.append(nav.step(pose, t, goal))
    return out


def test_it_waits_for_the_history_then_drives_the_path_nearest_the_goal():
    nav = navigator()
    cmds = feed(nav, (5.0, 5.0, 0.0), (20.0, 15.0), 0.0, 2.0)
    assert cmds[0].status == "waiting" and cmds[0].plan is None
    drive = next(c for c in cmds if c.status == "driving")
    assert drive.plan_status == "ok" and drive.chosen == 1  # 45 degrees left ends nearest
    assert drive.path[0] == pytest.approx([5.0, 5.0])  # map frame, from the robot
    assert drive.path[-1] == pytest.approx([5.0 + ENDS[1, 0], 5.0 + ENDS[1, 1]], abs=1e-5)
    assert drive.next_waypoint is not None and drive.heading is None
    assert {c.status for c in cmds} <= set(STATUSES)


def test_a_goal_behind_is_faced_by_turning_in_place_then_driven_to():
    nav = navigator()
    cmds = feed(nav, (0.0, 0.0, 0.0), (-20.0, 0.0), 0.0, 2.0)
    turn = next(c for c in cmds if c.status == "turning")
    assert turn.plan_status == "goal_behind" and abs(abs(turn.heading) - math.pi) < 1e-6
    cmds = feed(nav, (0.0, 0.0, math.pi), (-20.0, 0.0), 2.0, 3.5)  # now facing west
    assert cmds[-1].status == "driving" and cmds[-1].chosen == 0


def test_the_goal_within_its_radius_is_reached():
    nav = navigator(goal_radius=2.0)
    assert feed(nav, (0.0, 0.0, 0.0), (1.5, 1.0), 0.0, 0.5)[-1].status == "reached"


def test_no_clear_path_turns_in_steps_then_gives_up_as_stuck():
    nav = navigator(trajs=np.zeros_like(TRAJS), recovery_turn_deg=90.0, max_recovery_deg=180.0)
    pose = np.array([0.0, 0.0, 0.0])
    headings = []
    for i in range(4):
        cmds = feed(nav, pose, (0.0, 30.0), 2.0 * i, 2.0 * i + 2.0)
        last = cmds[-1]
        if last.status == "stuck":
            break
        assert last.status == "recovering"
        headings.append(last.heading)
        pose = np.array([0.0, 0.0, last.heading])  # the turn done
    assert last.status == "stuck" and "180 deg" in last.reason
    # the goal is to the left: both turns go that way, 90 degrees each
    assert np.degrees(headings) == pytest.approx([90.0, 180.0])
    assert len(nav.memory.dead_ends) == 1


def test_a_recovery_where_the_last_one_ended_goes_on_with_its_turns():
    blocked, clear = np.zeros_like(TRAJS), TRAJS
    gen = Fixed(blocked)
    nav = Navigator(Planner(gen, sensor=SENSOR), NavigatorConfig(recovery_turn_deg=45.0))
    cmds = feed(nav, (0.0, 0.0, 0.0), (0.0, 30.0), 0.0, 2.0)
    assert cmds[-1].status == "recovering" and nav.turned == 45.0
    gen.trajs = clear  # turned 45 degrees: a clear path
    cmds = feed(nav, (0.0, 0.0, cmds[-1].heading), (0.0, 30.0), 2.0, 4.0)
    assert cmds[-1].status == "driving" and nav.turned == 0.0
    gen.trajs = blocked  # drawn back 0.5 m on: blocked again
    cmds = feed(nav, (0.5, 0.0, 0.0), (0.0, 30.0), 4.0, 6.0)
    assert cmds[-1].status == "recovering" and nav.turned == 90.0  # the second step, not the first
    # far from there a recovery starts afresh
    gen.trajs = clear
    feed(nav, (0.5, 0.0, cmds[-1].heading), (0.0, 30.0), 6.0, 8.0)
    gen.trajs = blocked
    assert feed(nav, (10.0, 0.0, 0.0), (0.0, 30.0), 8.0, 10.0)[-1].status == "recovering"
    assert nav.turned == 45.0


class Carrot:
    """A route whose carrot is a fixed map-frame point, and the way ahead its straight line
    from where it was last asked."""

    def __init__(self, point):
        self.point, self.asked = np.asarray(point, float), []

    def carrot(self, position, reach):
        self.asked.append((position.copy(), reach))
        return self.point

    def ahead(self, length):
        return np.stack([self.asked[-1][0], self.point])


def test_with_a_route_progress_aims_at_the_carrot_not_the_goal():
    route = Carrot((10.0, -10.0))  # the route leads right; the goal lies ahead
    nav = Navigator(Planner(Fixed(TRAJS), sensor=SENSOR), route=route)
    drive = next(c for c in feed(nav, (0.0, 0.0, 0.0), (60.0, 0.0), 0.0, 2.0) if c.plan)
    assert drive.chosen == 2 and drive.target == pytest.approx([10.0, -10.0])
    assert route.asked[0][1] == nav.config.route_reach
    # the goal within reach: the route is no longer asked
    near = Navigator(Planner(Fixed(TRAJS), sensor=SENSOR), route=Carrot((10.0, -10.0)))
    drive = next(c for c in feed(near, (0.0, 0.0, 0.0), (14.0, 0.5), 0.0, 2.0) if c.plan)
    assert drive.chosen == 0


def test_the_route_never_overrides_the_clearance_check():
    blocked = TRAJS.copy()
    blocked[2] = 0.0  # the path the route wants has no length (nothing ahead that way)
    nav = Navigator(Planner(Fixed(blocked), sensor=SENSOR), route=Carrot((10.0, -10.0)))
    drive = next(c for c in feed(nav, (0.0, 0.0, 0.0), (60.0, 0.0), 0.0, 2.0) if c.plan)
    assert drive.chosen == 0 and drive.vetoed.tolist() == [False, False, True]


def test_stalled_progress_marks_a_dead_end_and_backtracks_to_the_best_frontier():
    nav = navigator(stall_distance=20.0)
    cmds = feed(nav, (0.0, 0.0, 0.0), (40.0, 0.0), 0.0, 1.5)
    assert cmds[-1].status == "driving" and nav.memory.frontiers  # the side branches
    # drive round a 4 m circle twice: 50 m without getting closer to the goal, the second
    # lap over places driven before (on the first, half the lap closes in on new ground)
    t = 1.5
    for a in np.linspace(0.0, 4 * math.pi, 120):
        t += 0.05
        nav.step((4.0 * math.sin(a), 4.0 - 4.0 * math.cos(a), a), t, (40.0, 0.0))
    assert nav.memory.dead_ends and nav.frontier is not None
    assert nav.target is not None


def drive_east(nav: Navigator, x0: float, x1: float, t: float, goal) -> float:
    """Poses every 0.25 m east along y = 0 from x0 to x1, 0.05 s apart; returns the time."""
    for x in np.arange(x0, x1 + 1e-9, 0.25):
        t += 0.05
        nav.step((x, 0.0, 0.0), t, goal)
    return t


def test_closing_in_on_new_ground_is_not_a_stall():
    nav = navigator(stall_distance=20.0)
    feed(nav, (0.0, 0.0, 0.0), (60.0, 0.0), 0.0, 1.5)
    nav.best = 0.0  # as if the goal had once been nearer: no gain for the next 60 m
    t = drive_east(nav, 0.0, 30.0, 1.5, (60.0, 0.0))
    assert not nav.memory.dead_ends and nav.frontier is None  # still closing in: no stall
    # looping over the same ground (back and forth on it) is
    for _ in range(3):
        for x in np.arange(30.0, 20.0, -0.25):
            t += 0.05
            nav.step((x, 0.0, math.pi), t, (60.0, 0.0))
        t = drive_east(nav, 20.0, 30.0, t, (60.0, 0.0))
    assert nav.memory.dead_ends


def test_backtracking_follows_the_way_back_and_gives_up_a_frontier_out_of_reach():
    # A scripted corridor: at the start the robot sees paths ahead, 45 degrees left (taken:
    # nearest the goal) and right, then drives 30 m east (over the end of the one ahead), away
    # from the goal in the north: progress stalls; the right branch is the frontier left.
    nav = navigator(stall_distance=20.0, frontier_budget=0.5, frontier_slack=0.0)
    goal = (0.0, 60.0)
    feed(nav, (0.0, 0.0, 0.0), goal, 0.0, 1.5)
    t = drive_east(nav, 0.0, 30.0, 1.5, goal)
    assert nav.memory.dead_ends and nav.frontier is not None
    assert nav.frontier.tolist() == pytest.approx([15 / math.sqrt(2), -15 / math.sqrt(2)])
    # the target is not the frontier across the corridor's wall but a carrot back along it
    x = nav.last_xy[0]
    target, way = nav._target(np.array([x, 0.0, 0.0]), np.array(goal))
    assert target[1] == pytest.approx(0.0) and target[0] == pytest.approx(x - 10.0, abs=0.5)
    # the route critic reads 25 m of that way: back west, then out along the branch
    assert way[-1][0] == pytest.approx(-way[-1][1]) and 0 < way[-1][0] < nav.frontier[0]
    # driving on east instead, half the way's length (before progress stalls again): given up
    budget = nav.frontier_left
    drive_east(nav, x, x + budget + 1.0, t, goal)
    assert nav.frontier is None and "out of reach" in nav.reason


def test_no_cadence_replan_while_the_follower_spins_the_robot_to_its_path():
    nav = navigator()
    first = [c for c in feed(nav, (0.0, 0.0, 0.0), (40.0, 0.0), 0.0, 1.5) if c.plan]
    assert len(first) == 1 and first[0].status == "driving"
    plans = []
    for k in range(45, 150):  # 3.5 s of turning on the spot (odometry: 0 m/s, 0.8 rad/s)
        t = k / 30
        if k % 3 == 0:
            nav.add_odometry(0.0, 0.8, t)
        if k % 10 == 0:
            nav.add_scan(empty_scan(), t)
            plans.append(nav.step((0.0, 0.0, 0.0), t, (40.0, 0.0)).plan)
    assert all(p is None for p in plans)  # the path kept till the spin ends
    nav.add_odometry(0.5, 0.0, 5.0)
    nav.add_scan(empty_scan(), 5.0)
    assert nav.step((0.0, 0.0, 0.0), 5.0, (40.0, 0.0)).plan is not None  # then replanned


def test_standing_still_is_a_stall_though_the_goal_came_closer_before():
    nav = navigator(stall_time=10.0)
    feed(nav, (0.0, 0.0, 0.0), (60.0, 0.0), 0.0, 1.5)
    drive_east(nav, 0.0, 12.0, 1.5, (60.0, 0.0))
    nav.best = 0.0  # as if the goal had once been nearer
    for t in np.arange(3.0, 20.0, 0.5):  # closing in over the last 10 m, then standing 17 s
        nav.step((12.0, 0.0, 0.0), t, (60.0, 0.0))
    assert nav.memory.dead_ends


def test_a_path_the_guard_would_stop_on_is_not_chosen():
    nav = navigator()
    feed(nav, (0.0, 0.0, 0.0), (40.0, 0.0), 0.0, 1.5)
    nav.obstacles = np.array([[2.0, 0.0]])  # the newest scan: a return 2 m straight ahead
    clear = nav._guarded(TRAJS.astype(np.float64), np.full(3, 15.0))
    assert clear[0] < 2.0 and clear[1:].tolist() == [15.0, 15.0]
    nav.obstacles = np.array([[5.0, 0.0]])  # beyond guard_distance (3 m): the planner's call
    assert nav._guarded(TRAJS.astype(np.float64), np.full(3, 15.0)).tolist() == [15.0] * 3


def test_reset_starts_a_run_afresh_with_the_same_planner():
    gen = Fixed(TRAJS)
    nav = Navigator(Planner(gen, sensor=SENSOR))
    feed(nav, (0.0, 0.0, 0.0), (-20.0, 0.0), 0.0, 2.0)
    nav.reset()
    assert gen.resets == 1 and nav.planner.history.newest_scan is None
    assert nav.mode == "wait" and not nav.memory.nodes and nav.odometer == 0.0
    fresh = navigator()
    a = feed(nav, (5.0, 5.0, 0.0), (20.0, 15.0), 0.0, 2.0)
    b = feed(fresh, (5.0, 5.0, 0.0), (20.0, 15.0), 0.0, 2.0)
    assert [c.status for c in a] == [c.status for c in b]


def test_its_config_is_checked():
    with pytest.raises(ConfigError, match="must include 'clearance'"):
        NavigatorConfig(critics=[CriticConfig("progress")])
    with pytest.raises(ConfigError, match="replan_hz"):
        NavigatorConfig(replan_hz=0.0)


def test_it_imports_without_simulator_world_generator_data_or_training():
    code = (
        "import sys, mtgnav.planning.navigator\n"
        "bad = ('mtgnav.simulation', 'mtgnav.world.campus', 'mtgnav.navigation', "
        "'mtgnav.data', 'mtgnav.training', 'mtgnav.evaluation', 'torch')\n"
        "print(sorted(m for m in sys.modules if m.startswith(bad)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
