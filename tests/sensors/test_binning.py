"""The compiled binning kernels' building blocks against NumPy's own answers."""

import numpy as np
import pytest

from mtgnav.sensors import _binning


@pytest.mark.parametrize("seed", range(6))
def test_percentile_is_numpys_to_the_bit(seed):
    # Continuous, rounded (many ties), heavy-tailed and constant samples; tiny and large sizes.
    rng = np.random.default_rng(seed)
    hist = np.zeros(4096, np.int64)
    for n in (1, 2, 3, 10, 97, 5000):
        for a in (
            rng.normal(size=n),
            np.round(rng.normal(size=n), 1),
            rng.exponential(size=n) ** 4,
            np.full(n, -0.6),
        ):
            for q in (0.0, 10.0, 50.0, 99.9, 100.0):
                assert _binning.percentile(a.copy(), n, q, hist) == np.percentile(a, q)
