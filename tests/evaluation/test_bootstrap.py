"""World-cluster bootstrap intervals: worlds are resampled whole, not frames."""

import json
import math

import numpy as np
import pytest

from mtgnav.evaluation.bootstrap import world_intervals, world_of
from mtgnav.evaluation.harness import summarise, write_results
from mtgnav.world.classes import CLASS_NAMES


def _rec(method: str, world: str, i: int, coverage: float, **kw) -> dict:
    base = {"non_traversable": 0.1, "diversity": 1.0, "min_fde": 0.5, "all_covered": 1.0}
    base |= {f"nt_length_{n}": 0.0 for n in CLASS_NAMES}
    return {"method": method, "frame_id": f"{world}/{i:05d}", "coverage": coverage,
            "time_ms": 2.0, **base, **kw}  # fmt: skip


def test_world_of_is_the_frame_id_up_to_its_index():
    assert world_of("campus-0031/00056") == "campus-0031"
    assert world_of("fresh60913-03/00001") == "fresh60913-03"


def test_two_worlds_of_constant_values_give_the_interval_of_their_resampled_means():
    """World a: 3 frames at coverage 0 ; world b: 1 frame at 1. Resampling worlds, a resample
    holds (a, a), (a, b) or (b, b): frame means 0, 1/4 and 1 with probabilities 1/4, 1/2, 1/4,
    so the 95% interval is [0, 1]. Resampling frames would give a far narrower one."""
    recs = [_rec("m", "a", i, 0.0) for i in range(3)] + [_rec("m", "b", 0, 1.0)]
    iv = world_intervals(recs, n_resamples=4000)["m"]
    assert iv["worlds"] == 2
    assert iv["coverage"] == [0.0, 1.0]
    assert iv["non_traversable"] == pytest.approx([0.1, 0.1])  # the same in every world
    assert iv["time_ms_median"] == [2.0, 2.0]


def test_the_share_of_resamples_follows_the_world_weights():
    """Ten worlds, one frame each, coverage 0..0.9: the interval brackets the mean 0.45 and
    matches the spread of a mean of ten draws (std 0.287 / sqrt(10) = 0.091) to within 20%."""
    recs = [_rec("m", f"w{k}", 0, k / 10) for k in range(10)]
    lo, hi = world_intervals(recs, n_resamples=4000)["m"]["coverage"]
    sd = np.std(np.arange(10) / 10) / math.sqrt(10)
    assert lo < 0.45 < hi
    assert (hi - lo) / (2 * 1.96 * sd) == pytest.approx(1.0, abs=0.2)


def test_one_world_gives_no_spread_and_undefined_frames_are_skipped():
    recs = [_rec("m", "a", i, 0.5 + 0.1 * i, min_fde=math.nan) for i in range(3)]
    iv = world_intervals(recs)["m"]
    assert iv["coverage"] == pytest.approx([0.6, 0.6])
    assert all(math.isnan(x) for x in iv["min_fde"])


def test_methods_see_the_same_world_draws():
    recs = [_rec(m, f"w{k}", 0, k / 10) for m in ("x", "y") for k in range(10)]
    iv = world_intervals(recs)
    assert iv["x"]["coverage"] == iv["y"]["coverage"]


def test_results_json_keeps_its_summary_and_adds_the_intervals(tmp_path):
    recs = [_rec("m", "a", 0, 0.2, min_fde=math.nan), _rec("m", "b", 0, 0.4)]
    summary = summarise(recs)
    write_results(tmp_path, recs, summary, world_intervals(recs))
    body = json.loads((tmp_path / "results.json").read_text())
    assert body["summary"]["m"]["coverage"] == pytest.approx(0.3) and len(body["frames"]) == 2
    assert body["intervals"]["m"]["coverage"] == pytest.approx([0.2, 0.4])
    assert body["intervals"]["m"]["worlds"] == 2
    assert "world-cluster" in body["intervals"]["method"]
