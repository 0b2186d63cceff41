"""Refining paths on a predicted grid: the sampler and the energy are the training term's
(torch's grid_sample and autograd agree), a path over a predicted obstacle moves off it keeping
its shape, a clear path stays as it was, and the planner refines and reports off-walkway shares
when the generator predicts a grid."""

import numpy as np
import pytest
import torch

from mtgnav.config import ConfigError
from mtgnav.generators.api import Generated, TraversabilityGrid
from mtgnav.models.losses import sample_grid, traversability_loss
from mtgnav.planning import Planner, PlannerConfig
from mtgnav.planning.refine import (
    RefineConfig,
    hinge_energy,
    offwalk_share,
    refine_paths,
    sample_bilinear,
)
from mtgnav.sensors.synthetic import box_observation
from mtgnav.world.localgrid import LocalGridConfig

GRID = LocalGridConfig(x_range=(-4.0, 20.0), y_range=(-12.0, 12.0), resolution=0.8)


def corridor_sdf(half_width: float = 2.0) -> np.ndarray:
    """Signed distance of a walkway |y| <= half_width along x, on GRID's cell centres."""
    y = GRID.frame.centres()[..., 1]
    return (half_width - np.abs(y)).astype(np.float32)


def straight(y_end: float, n: int = 16) -> np.ndarray:
    """(1, n, 2) a path from the robot to (15, y_end)."""
    s = np.linspace(0, 1, n + 1)[1:]
    return np.stack([15.0 * s, y_end * s], -1)[None]


@pytest.mark.parametrize("seed", range(3))
def test_the_sampler_and_its_gradient_are_grid_samples(seed):
    rng = np.random.default_rng(seed)
    field = rng.normal(size=GRID.shape)
    pts = rng.uniform(-6, 22, (3, 40, 2))  # some beyond the grid: border values, no gradient
    value, grad = sample_bilinear(field, GRID.frame, pts)
    p = torch.tensor(pts[None], requires_grad=True)
    want = sample_grid(torch.tensor(field)[None], p, GRID)
    want.sum().backward()
    np.testing.assert_allclose(value, want.detach().numpy()[0], atol=1e-12)
    np.testing.assert_allclose(grad, p.grad.numpy()[0], atol=1e-12)


def test_the_energy_is_the_training_term_and_its_gradient_autograds():
    rng = np.random.default_rng(4)
    field = rng.normal(size=GRID.shape)
    trajs = rng.uniform(-1, 12, (3, 16, 2))
    energy, grad = hinge_energy(trajs, field, GRID.frame, 0.5, 4)
    t = torch.tensor(trajs[None], requires_grad=True)
    loss = traversability_loss(t, torch.tensor(field)[None], GRID, 0.5, 4)  # mean over K T n
    loss.backward()
    scale = trajs.shape[0] * trajs.shape[1]  # energy: sum over points / n
    np.testing.assert_allclose(energy.sum() / scale, loss.item(), rtol=1e-12)
    np.testing.assert_allclose(grad, t.grad.numpy()[0] * scale, atol=1e-12)


def test_a_path_over_predicted_grass_moves_onto_the_walkway_and_keeps_its_shape():
    sdf = corridor_sdf()
    path = straight(4.0)  # drifts 4 m left: its second half leaves the 2 m walkway
    refined = refine_paths(path, sdf, GRID.frame, RefineConfig(steps=30))
    before, _ = hinge_energy(path, sdf, GRID.frame, 0.5, 4)
    after, _ = hinge_energy(refined, sdf, GRID.frame, 0.5, 4)
    assert after[0] < 0.5 * before[0]
    assert np.abs(refined[0, -1, 1]) < 3.0  # the end came back towards the walkway
    assert np.all(np.diff(refined[0, :, 0]) > 0)  # still goes forward, step by step
    # it stays a smooth path: step deviations from the original are small everywhere
    steps = np.diff(refined[0], axis=0, prepend=0.0) - np.diff(path[0], axis=0, prepend=0.0)
    assert np.abs(steps).max() < 0.5


def test_a_clear_path_is_left_exactly_as_it_was():
    path = straight(0.5)
    refined = refine_paths(path, corridor_sdf(), GRID.frame)
    np.testing.assert_array_equal(refined, path.astype(np.float32))


def test_no_steps_is_the_identity_and_bad_settings_are_refused():
    path = straight(4.0)
    np.testing.assert_array_equal(
        refine_paths(path, corridor_sdf(), GRID.frame, RefineConfig(steps=0)),
        path.astype(np.float32),
    )
    with pytest.raises(ConfigError, match="steps"):
        RefineConfig(steps=-1)
    with pytest.raises(ConfigError, match="step_size"):
        RefineConfig(step_size=float("nan"))


def test_the_offwalk_share_is_the_length_share_on_predicted_non_traversable_cells():
    sdf = corridor_sdf()
    grid = TraversabilityGrid(logits=sdf, sdf=sdf, frame=GRID.frame)
    sideways = np.stack([np.zeros(16), np.linspace(1, 16, 16)], -1)[None]  # y from 0 to 16
    share = offwalk_share(np.concatenate([straight(0.0), sideways]), grid)
    assert share[0] == 0.0
    # cells with centres |y| <= 1.2 hold sdf > 0: the walkway ends at y = 1.6
    np.testing.assert_allclose(share[1], 1 - 1.6 / 16, atol=1e-3)


class Predicting:
    """A generator whose prediction says: the walkway is |y| <= 2."""

    name = "predicting"

    def __init__(self, trajs):
        sdf = corridor_sdf()
        self.out = Generated(trajs, None, TraversabilityGrid(sdf, sdf, GRID.frame))

    def generate(self, obs):
        return self.out


def test_the_planner_refines_on_the_prediction_and_reports_offwalk_shares():
    trajs = np.concatenate([straight(0.0), straight(6.0)]).astype(np.float32)
    obs = box_observation([])
    plan = Planner(Predicting(trajs)).plan(obs, goal=(15.0, 6.0))
    np.testing.assert_array_equal(plan.unrefined, trajs)
    assert plan.offwalk.shape == (2,) and plan.offwalk[0] == 0.0
    raw = offwalk_share(trajs, plan.traversability)
    assert plan.offwalk[1] < raw[1]  # refinement brought the drifting path back
    assert "refine" in plan.timings_ms
    record = plan.to_json()
    assert record["refined"] and record["paths"][0]["offwalk"] == 0.0
    off = Planner(Predicting(trajs), config=PlannerConfig(refine=RefineConfig(enabled=False)))
    plan = off.plan(obs)
    assert plan.unrefined is None
    np.testing.assert_array_equal(plan.raw_trajectories, trajs)
    np.testing.assert_allclose(plan.offwalk, raw)
