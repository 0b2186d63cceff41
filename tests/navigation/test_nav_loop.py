"""The closed loop as a specification: a planner drives the robot to the goal, turns to a goal
behind it, gives up in a closed room, and a run ends for the documented reasons."""

import math

import numpy as np
import pytest
from nav_worlds import hand_map, settings

from mtgnav.navigation import NavConfig, NavWorld, navigate
from mtgnav.navigation.benchmark import make_planner
from mtgnav.navigation.loop import Contacts, drive_command, run_outcome
from mtgnav.navigation.robot import MotionConfig, Pursuit
from mtgnav.planning.navigator import NavCommand, NavigatorConfig
from mtgnav.spec import SensorSpec
from mtgnav.world.classes import Cls
from mtgnav.world.people import Crowd

QUICK = NavConfig(min_timeout=30.0)


def test_straight_to_the_goal_reaches_it_along_a_clear_lane(lane):
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), QUICK, 0)
    assert run.outcome == "reached" and run.success
    assert run.final_distance <= QUICK.navigator.goal_radius
    assert run.distance == pytest.approx(28.0 - QUICK.navigator.goal_radius, abs=0.5)
    assert sum(run.nt_distance.values()) == 0.0
    assert {p.status for p in run.plans} == {"ok"}
    # replanning at 1 Hz on a 3 Hz lidar: one plan every 3 scans, about one per second
    gaps = np.diff([p.t for p in run.plans])
    assert np.allclose(gaps, 1.0, atol=1e-6)


def test_a_goal_behind_the_robot_is_first_faced_by_turning_in_place(lane):
    run = navigate(lane, make_planner("beeline", lane), (20.0, 6.0, 0.0), (8.0, 6.0), QUICK, 0)
    assert run.plans[0].status == "goal_behind"
    assert run.plans[1].status == "ok"
    # the turn happened on the spot
    turning = run.poses[run.times <= run.plans[1].t]
    assert np.hypot(*(turning[:, :2] - [20.0, 6.0]).T).max() < 0.1
    assert abs(math.cos(run.plans[1].pose[2]) + 1.0) < 0.01  # now facing west
    assert run.outcome == "reached"


def test_a_robot_walled_in_turns_round_in_steps_then_gives_up_as_stuck(room):
    cfg = NavConfig(navigator=NavigatorConfig(recovery_turn_deg=90.0, max_recovery_deg=360.0))
    run = navigate(room, make_planner("beeline", room), (6.0, 6.0, 0.0), (6.0, 20.0), cfg, 0,
                   shortest=20.0)  # fmt: skip
    assert run.outcome == "stuck"
    assert [p.status for p in run.plans] == ["no_clear_path"] * 5  # 4 turns of 90 deg, then out
    headings = np.degrees([p.pose[2] for p in run.plans[:4]])
    # the goal is to the left (north): every turn goes the same way, 90 degrees each
    assert np.allclose(np.diff(np.unwrap(np.radians(headings))), math.pi / 2, atol=0.05)
    assert run.distance < 0.2


def test_driving_over_the_lawn_ends_the_run_off_route(lawn):
    cfg = NavConfig(max_nt_distance=5.0)
    run = navigate(lawn, make_planner("beeline", lawn), (3.0, 6.0, 0.0), (39.0, 6.0), cfg, 0,
                   shortest=36.0)  # fmt: skip
    assert run.outcome == "off_route"
    assert run.nt_distance["grass"] == pytest.approx(5.0, abs=0.1)
    assert run.nt_distance["road"] == 0.0


def test_the_oracle_drives_through_the_planner_to_the_goal(lane):
    run = navigate(lane, make_planner("map-oracle", lane), (5.0, 6.0, 0.0), (33.0, 6.0), QUICK, 0)
    assert run.outcome == "reached"
    assert all(p.trajectories.shape == (5, 16, 2) for p in run.plans)
    # near the goal the oracle's first path leads to the goal itself, not 15 m beyond it
    last = run.plans[-1]
    end = last.pose[:2] + last.trajectories[last.chosen, -1] @ np.eye(2)
    assert np.hypot(*(end - [33.0, 6.0])) < 0.5


def test_a_run_repeats_exactly_for_its_seed(lane):
    runs = [
        navigate(lane, make_planner("geometric", lane), (5.0, 6.0, 0.3), (20.0, 6.0), QUICK, 7)
        for _ in range(2)
    ]
    assert np.array_equal(runs[0].poses, runs[1].poses)
    other = navigate(lane, make_planner("geometric", lane), (5.0, 6.0, 0.3), (20.0, 6.0), QUICK, 8)
    assert not np.array_equal(runs[0].poses, other.poses)  # the noise is the seed's


def person_at(x, y, radius=0.3) -> Crowd:
    """One person standing at (x, y)."""
    wp = np.array([[[x, y], [x, y]]], float)
    one = np.ones(1)
    return Crowd(wp, np.zeros(1), radius * one, 1.7 * one, np.zeros(1), np.zeros(1, bool))


def test_the_robot_brakes_and_turns_away_before_a_person_standing_on_the_lane(lane):
    person = person_at(14.0, 6.0)
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), QUICK, 0,
                   crowd=person)  # fmt: skip
    gap = np.hypot(*(run.poses[:, :2] - [14.0, 6.0]).T).min()
    assert gap > 0.3 + 0.3  # never touched
    assert "no_clear_path" in {p.status for p in run.plans}  # the lane is blocked for a beeline
    assert run.outcome != "pedestrian"


def test_how_a_run_ends(lane, room):
    cfg = NavConfig()
    goal = np.array([33.0, 6.0])
    no_nt = dict.fromkeys(["road", "grass", "curb", "other"], 0.0)

    def outcome(world, xy, v=1.0, t=1.0, crowd=None, nt=no_nt, yaw=0.0):
        pose = np.array([*xy, yaw], float)
        contacts = Contacts(crowd or Crowd.empty(), world.settings.task.robot_radius)
        return run_outcome(world, contacts, pose, goal, t, v, nt, 100.0, cfg)

    assert outcome(lane, (10.0, 6.0)) is None
    assert outcome(lane, (31.5, 6.0)) == "reached"  # within 2 m
    assert outcome(room, (3.2, 6.0)) == "collision"  # 0.2 m from the wall, radius 0.3
    assert outcome(room, (3.4, 6.0)) is None
    assert outcome(lane, (10.0, 6.0), crowd=person_at(10.5, 6.0)) == "pedestrian"
    assert outcome(lane, (10.0, 6.0), v=0.0, crowd=person_at(10.5, 6.0)) is None  # at rest
    assert outcome(lane, (10.0, 6.0), crowd=person_at(10.5, 6.0), yaw=math.pi) is None  # behind
    assert outcome(lane, (10.0, 6.0), v=1.0, crowd=walker()) is None  # it walks in faster
    assert outcome(lane, (10.0, 6.0), v=2.0, crowd=walker()) == "pedestrian"
    assert outcome(lane, (-0.5, 6.0)) == "left_map"
    assert outcome(lane, (10.0, 6.0), nt=no_nt | {"road": 20.0}) == "off_route"
    assert outcome(lane, (10.0, 6.0), t=100.0) == "timeout"


def walker() -> Crowd:
    """One person walking west at 1.5 m/s along y = 6, at (10.5, 6) at t = 1 s."""
    return Crowd(np.array([[[20.0, 6.0], [0.0, 6.0]]]), np.array([1.5]), np.array([0.3]),
                 np.array([1.7]), np.array([10.0 - 0.5 - 1.5]), np.zeros(1, bool))  # fmt: skip


def test_a_pedestrian_contact_is_judged_once_at_first_contact(lane):
    radius = lane.settings.task.robot_radius
    person = person_at(10.5, 6.0)
    east, west = np.array([10.0, 6.0, 0.0]), np.array([10.0, 6.0, math.pi])
    # touched first while backing off (facing away): not the robot's fault, and creeping on
    # towards the person during the same contact is not judged again
    contacts = Contacts(person, radius)
    assert not contacts.fault(1.0, west, 1.0)
    assert not contacts.fault(1.1, east, 1.0)
    assert contacts.other == 1
    # a new contact, moving towards the person: the robot's fault
    assert Contacts(person, radius).fault(1.0, east, 1.0)


def test_contacts_while_standing_are_counted_apart_and_do_not_end_the_run(lane):
    radius = lane.settings.task.robot_radius
    contacts = Contacts(walker(), radius)
    assert not contacts.fault(1.0, np.array([10.0, 6.0, 0.0]), 0.0)
    assert contacts.standing == 1 and contacts.other == 0
    assert not contacts.fault(1.1, np.array([10.0, 6.0, 0.0]), 0.0)  # the same contact
    assert contacts.standing == 1


def test_a_shipped_model_drives_through_the_planner_on_its_own_lidar():
    m = hand_map((30.0, 12.0), [(Cls.SIDEWALK, 0.0, 30.0, 4.0, 8.0)], "lane-vlp16")
    world = NavWorld.build(m, settings(sensor=SensorSpec()), seed=0)  # 0.2-degree columns
    planner = make_planner("mtg", world)
    assert planner.generator.name == "mtg"
    run = navigate(world, planner, (4.0, 6.0, 0.0), (16.0, 6.0), QUICK, 0)
    assert run.plans and all(p.trajectories.shape == (5, 16, 2) for p in run.plans)
    assert run.outcome == "reached"


def test_a_slower_replanning_rate_plans_every_n_th_scan(lane):
    cfg = NavConfig(navigator=NavigatorConfig(replan_hz=0.2), min_timeout=30.0)
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), cfg, 0)
    assert run.outcome == "reached"
    assert np.allclose(np.diff([p.t for p in run.plans]), 5.0, atol=1e-6)  # every 15th scan


def crosser(phase: float) -> Crowd:
    """One person walking north across the lane at x = 14 at 1 m/s (``phase``: metres walked
    from y = -20 at t = 0)."""
    return Crowd(np.array([[[14.0, -20.0], [14.0, 40.0]]]), np.array([1.0]), np.array([0.3]),
                 np.array([1.7]), np.array([phase]), np.zeros(1, bool))  # fmt: skip


def test_the_robot_yields_to_a_person_crossing_its_path_then_drives_on(lane):
    person = crosser(18.5)  # on the lane (y 4 .. 8) at t = 5.5 .. 9.5 s, as the robot arrives
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), QUICK, 0,
                   crowd=person)  # fmt: skip
    assert run.outcome == "reached"
    assert run.statuses.get("yielding", 0) > 0  # it stopped for the person
    where = np.array([person.positions(t)[0] for t in run.times])
    gap = np.hypot(*(run.poses[:, :2] - where).T).min()
    assert gap > 0.3 + 0.3 and run.contacts_standing == 0


def test_a_person_walking_into_the_robot_at_rest_does_not_end_the_run(lane):
    walker = Crowd(np.array([[[6.2, 6.0], [-30.0, 6.0]]]), np.array([1.5]), np.array([0.3]),
                   np.array([1.7]), np.zeros(1), np.zeros(1, bool))  # fmt: skip
    run = navigate(lane, make_planner("beeline", lane), (5.0, 6.0, 0.0), (33.0, 6.0), QUICK, 0,
                   crowd=walker)  # fmt: skip
    assert run.contacts_standing == 1  # while the history filled, the robot standing
    assert run.outcome == "reached"


def test_the_driver_follows_only_the_commands_own_path():
    motion = MotionConfig()
    old = Pursuit.along(np.array([[0.0, 0.0], [10.0, 0.0]]))  # the path followed before
    state = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    drive = NavCommand("driving", "", old.path, 1)
    assert drive_command(drive, state, old, motion)[0] > 0
    waiting = NavCommand("yielding", "people in the way", np.zeros((0, 2)), 1, max_speed=0.0)
    assert drive_command(waiting, state, old, motion) == (0.0, 0.0)  # stands, path or not
    capped = NavCommand("yielding", "", old.path, 1, max_speed=0.5)
    assert 0 < drive_command(capped, state, old, motion)[0] <= 0.5
    turn = NavCommand("turning", "", np.zeros((0, 2)), 1, heading=1.0)
    assert drive_command(turn, state, old, motion) == (0.0, 0.0)  # stops before turning
    assert drive_command(turn, state * [1, 1, 1, 0, 0], old, motion)[1] > 0
