"""World seeds carry a purpose: datasets keep their derivation, the benchmark and tests get
worlds of their own."""

import numpy as np
import pytest

from mtgnav.data.builder import synth_specs
from mtgnav.navigation.benchmark import procedural_worlds
from mtgnav.seeds import PURPOSES, SeedError, world_seed


def test_a_dataset_keeps_the_seeds_it_always_had():
    for seed, i in [(0, 0), (0, 49), (1, 3), (1000, 7)]:
        old = int(np.random.SeedSequence([seed, i]).generate_state(1)[0])
        assert world_seed(seed, i, "dataset") == old
    assert synth_specs(3, 0)[2].seed == world_seed(0, 2, "dataset")


def test_each_purpose_draws_other_worlds_from_the_same_seed():
    drawn = {p: {world_seed(s, i, p) for s in range(3) for i in range(200)} for p in PURPOSES}
    for a in PURPOSES:
        for b in PURPOSES:
            if a < b:
                assert not drawn[a] & drawn[b], (a, b)


def test_the_default_benchmark_meets_no_world_of_a_dataset_of_the_same_seed():
    bench = {w.seed for w in procedural_worlds(8, 1)}
    assert bench == {world_seed(1, i, "navigation") for i in range(8)}
    for seed in (0, 1):
        assert not bench & {spec.seed for spec in synth_specs(200, seed)}


def test_an_unknown_purpose_is_refused():
    with pytest.raises(SeedError, match="unknown seed purpose 'benchmark'"):
        world_seed(0, 0, "benchmark")
