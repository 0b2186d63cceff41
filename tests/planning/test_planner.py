"""The Planner: construction from every kind of generator, the paper's path choice, statuses,
the Plan's JSON, and that nothing non-finite ever leaves it."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mtgnav
from mtgnav.errors import MtgnavError
from mtgnav.generators.api import Generated
from mtgnav.planning import Plan, Planner, PlannerConfig, PlanningError
from mtgnav.planning.planner import choose_path, next_waypoint
from mtgnav.sensors.scan import ObservationError, Scan
from mtgnav.sensors.synthetic import box_observation
from mtgnav.spec import SensorSpec

CFG = PlannerConfig()
# Four paths, ends at: ahead (15, 0), left (10, 10), right (10, -10), slightly left (14, 3).
ENDS = np.array([[15.0, 0.0], [10.0, 10.0], [10.0, -10.0], [14.0, 3.0]])
TRAJS = np.linspace(0, 1, 17)[1:, None, None].transpose(1, 0, 2) * ENDS[:, None, :]  # (4,16,2)
NONE_BLOCKED = np.zeros(4, bool)


class Fixed:
    """A generator returning fixed paths and confidences."""

    name = "fixed"

    def __init__(self, trajs, confidence=None):
        self.out = Generated(trajs, confidence)

    def generate(self, obs):
        return self.out


def test_choice_is_the_clear_path_ending_nearest_the_goal():
    assert choose_path(TRAJS, None, NONE_BLOCKED, np.array([9.0, 11.0]), CFG) == ("ok", 1)
    assert choose_path(TRAJS, None, NONE_BLOCKED, np.array([10.0, -9.0]), CFG) == ("ok", 2)
    # The nearest is blocked: the next nearest clear one.
    blocked = np.array([False, True, False, False])
    assert choose_path(TRAJS, None, blocked, np.array([9.0, 11.0]), CFG) == ("ok", 3)


def test_near_ties_are_broken_by_confidence():
    goal = np.array([20.0, 1.5])  # 5.22 m from path 0's end, 6.18 m from path 3's end
    conf = np.array([0.2, 0.9, 0.9, 0.8])
    assert choose_path(TRAJS, conf, NONE_BLOCKED, goal, CFG) == ("ok", 0)  # 0.96 m apart
    wide = PlannerConfig(tie_margin=1.0)
    assert choose_path(TRAJS, conf, NONE_BLOCKED, goal, wide) == ("ok", 3)


def test_statuses_never_pick_silently():
    all_blocked = np.ones(4, bool)
    assert choose_path(TRAJS, None, all_blocked, np.array([10.0, 0.0]), CFG) == (
        "no_clear_path",
        None,
    )
    assert choose_path(TRAJS, None, NONE_BLOCKED, None, CFG) == ("no_goal", None)
    assert choose_path(TRAJS, None, NONE_BLOCKED, np.array([-5.0, 1.0]), CFG) == (
        "goal_behind",
        None,
    )
    assert choose_path(TRAJS, None, NONE_BLOCKED, np.array([0.1, 5.0]), CFG)[0] == "ok"  # 89 deg
    assert choose_path(TRAJS, None, all_blocked, np.array([0.2, 0.1]), CFG) == (
        "goal_reached",
        None,
    )


def test_next_waypoint_is_the_first_beyond_the_lookahead():
    path = np.array([[0.3, 0.0], [0.6, 0.1], [1.0, 0.2]])
    np.testing.assert_allclose(next_waypoint(path, 0.5), [0.6, 0.1])
    np.testing.assert_allclose(next_waypoint(path, 5.0), [1.0, 0.2])


def test_plan_with_any_generator_object():
    planner = Planner(Fixed(TRAJS, np.array([0.5, 0.6, 0.7, 0.8])))
    plan = planner.plan(box_observation([]), goal=(9.0, 11.0))
    assert plan.status == "ok" and plan.chosen == 1 and plan.generator == "fixed"
    np.testing.assert_allclose(plan.next_waypoint, TRAJS[1, 0])
    np.testing.assert_allclose(plan.chosen_path, TRAJS[1])
    assert not plan.blocked.any()


def test_blocked_paths_truncated_on_request():
    post = (7.0, 8.0, -1.0, 1.0, 1.5)  # on the straight-ahead path only
    obs = box_observation([post])
    plan = Planner(Fixed(TRAJS)).plan(obs, goal=(15.0, 0.0))
    assert plan.blocked.tolist() == [True, False, False, False]
    assert plan.chosen == 3  # the nearest clear one to the goal
    np.testing.assert_array_equal(plan.trajectories, plan.raw_trajectories)
    cut = Planner(Fixed(TRAJS), config=PlannerConfig(truncate_blocked=True)).plan(obs)
    assert cut.trajectories[0, :, 0].max() <= 7.0 - 0.3 + 0.05
    np.testing.assert_array_equal(cut.trajectories[1:], cut.raw_trajectories[1:])
    assert cut.to_json()["truncated"] is True


def test_plan_json_is_strict_and_complete():
    plan = Planner("straight").plan(box_observation([]), goal=(10.0, 0.0))
    text = json.dumps(plan.to_json(), allow_nan=False)
    data = json.loads(text)
    assert data["status"] == "ok" and data["chosen"] == plan.chosen
    assert len(data["paths"]) == len(plan.trajectories)
    assert data["paths"][0]["confidence"] is None  # straight has no confidence
    assert data["paths"][0]["offwalk"] is None  # nor a predicted grid
    assert set(data["paths"][0]) == {
        "waypoints",
        "confidence",
        "offwalk",
        "clear_length_m",
        "path_length_m",
        "blocked",
    }


def test_shipped_model_through_the_planner():
    plan = Planner.from_pretrained("mtg").plan(box_observation([]), goal=(12.0, 2.0))
    assert isinstance(plan, Plan)
    assert plan.trajectories.shape == (5, 16, 2) and plan.confidence.shape == (5,)
    assert plan.status == "ok" and plan.chosen is not None


def test_checkpoint_folder_through_the_planner():
    folder = Path(mtgnav.__file__).parent / "assets" / "checkpoints" / "mtg1"
    planner = Planner.from_checkpoint(folder)
    assert planner.sensor == SensorSpec() and planner.task.k == 5
    plan = planner.plan(box_observation([]), goal=(12.0, -2.0))
    assert plan.trajectories.shape == (5, 16, 2) and plan.status == "ok"


def test_planner_errors_name_the_problem(tmp_path):
    with pytest.raises(PlanningError, match="no shipped weights named 'geometric'"):
        Planner.from_pretrained("geometric")
    with pytest.raises(PlanningError, match="no checkpoint folder"):
        Planner.from_checkpoint(tmp_path / "nope")
    with pytest.raises(PlanningError, match="ground truth"):
        Planner("oracle")
    with pytest.raises(PlanningError, match="unknown backend"):
        Planner("mtg", backend="tensorrt")
    with pytest.raises(MtgnavError, match="unknown generator"):
        Planner("no-such-generator")
    planner = Planner("straight")
    with pytest.raises(PlanningError, match="goal"):
        planner.plan(box_observation([]), goal=(np.nan, 1.0))
    other = box_observation([], sensor=SensorSpec(azimuth_resolution_deg=0.4))
    with pytest.raises(ObservationError, match="beam layout"):
        planner.plan(other)


def test_few_returns_give_a_flagged_finite_plan():
    obs = box_observation([(6.0, 7.0, -4.0, 4.0, 2.0)])
    pts = obs.geometry.directions()[obs.ranges[-1] > 0] * obs.ranges[-1][obs.ranges[-1] > 0, None]
    sparse = pts[:: len(pts) // 300]
    plan = Planner.from_pretrained("mtg").plan_clouds([sparse], goal=(10.0, 0.0))
    assert plan.low_confidence
    assert any(w.startswith("few_returns") for w in plan.warnings)
    for a in (plan.trajectories, plan.confidence, plan.clear_length, plan.path_length):
        assert np.all(np.isfinite(a))


def test_planning_imports_no_torch_training_data_or_evaluation():
    code = (
        "import sys, mtgnav.planning, mtgnav.planning.plot\n"
        "bad = [m for m in sys.modules if m == 'torch' or m.startswith(("
        "'mtgnav.training', 'mtgnav.data', 'mtgnav.evaluation', 'mtgnav.models'))]\n"
        "print(bad); assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_plans_report_their_stage_timings():
    obs = box_observation([])
    cloud = Scan(obs.ranges[-1], obs.intensity[-1], obs.geometry).points()
    plan = Planner("straight").plan_clouds([cloud], goal=(10.0, 0.0))
    stages = {"binning", "history", "model", "refine", "safety", "choice", "total"}
    assert set(plan.timings_ms) == stages and set(plan.cpu_ms) == stages
    assert plan.timings_ms["binning"] > 0  # plan_clouds binned the cloud
    parts = sum(v for k, v in plan.timings_ms.items() if k != "total")
    assert parts <= plan.timings_ms["total"] + 1e-6
    data = json.loads(json.dumps(plan.to_json(), allow_nan=False))
    assert set(data["timings_ms"]) == stages
    assert Planner("straight").plan(box_observation([])).timings_ms["binning"] == 0.0
