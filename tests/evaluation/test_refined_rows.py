"""A generator that predicts a traversability grid gets a refined row in Table I and its head's
IoU: 1 for a prediction equal to the truth, lower for a wrong one, no row for others."""

import csv

import numpy as np
import pytest

from mtgnav.evaluation.harness import (
    REFINED,
    markdown_table,
    run_evaluation,
    true_head_grid,
)
from mtgnav.generators.api import Generated, TraversabilityGrid, make_generator
from mtgnav.planning.refine import RefineConfig
from mtgnav.world.localgrid import LocalGridConfig

HEAD = LocalGridConfig((-10.0, 30.0), (-20.0, 20.0), 0.8).frame


class Seeing:
    """Straight paths and a predicted grid: the truth (``flip=False``) or its negation."""

    def __init__(self, name, frames, flip=False):
        self.name, self.flip = name, flip
        self.truth = {id(f.observation): true_head_grid(f, HEAD) for f in frames}
        self.paths = make_generator("straight")

    def generate(self, obs):
        sdf = self.truth[id(obs)]
        sdf = -sdf if self.flip else sdf
        out = self.paths.generate(obs)
        return Generated(out.trajectories, out.confidence, TraversabilityGrid(sdf, sdf, HEAD))


@pytest.fixture(scope="module")
def evaluated(frames, tmp_path_factory):
    out = tmp_path_factory.mktemp("refined")
    gens = [Seeing("right", frames), Seeing("wrong", frames, flip=True), "straight"]
    summary = run_evaluation(gens, frames, out, progress=False, warmup=0)
    return out, summary


def test_predicting_generators_get_a_refined_row_and_their_iou(evaluated):
    out, summary = evaluated
    assert list(summary) == [
        "oracle",
        "right",
        "right" + REFINED,
        "wrong",
        "wrong" + REFINED,
        "straight",
    ]
    assert summary["right"]["head_iou"] == 1.0 and summary["right" + REFINED]["head_iou"] == 1.0
    assert summary["wrong"]["head_iou"] < 0.5
    assert "head_iou" not in summary["straight"]
    # the refined row holds other paths (the straight ones run into the post and the wall)
    assert summary["right" + REFINED]["coverage"] != summary["right"]["coverage"]
    assert "Head IoU" in markdown_table(summary).splitlines()[0]
    with open(out / "per_frame.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["head_union"] for r in rows if r["method"] == "straight"} == {""}


def test_refinement_can_be_switched_off(frames, tmp_path):
    summary = run_evaluation(
        [Seeing("right", frames)],
        frames,
        tmp_path,
        progress=False,
        warmup=0,
        refine=RefineConfig(enabled=False),
    )
    assert list(summary) == ["oracle", "right"]
    assert np.isfinite(summary["right"]["head_iou"])
