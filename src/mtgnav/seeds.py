"""World seeds with a purpose: datasets, the navigation benchmark and tests each draw their own
worlds, so that no two of them meet the same world by accident.

``world_seed(seed, i, "dataset")`` is the derivation datasets always used (``SeedSequence([seed,
i])``), so dataset ids do not change; every other purpose adds its own tag to the entropy.
"""

from __future__ import annotations

import zlib

import numpy as np

from mtgnav.errors import MtgnavError

PURPOSES = ("dataset", "navigation", "test")
"""dataset: ``data synth`` / ``build`` worlds; navigation: ``navigate benchmark``'s fresh
campuses; test: worlds a test draws for itself."""


class SeedError(MtgnavError, ValueError):
    """A seed purpose that is not one of ``PURPOSES``."""


def purpose_tag(purpose: str) -> int:
    """The 32-bit word a purpose adds to the seed's entropy (CRC-32 of its name)."""
    if purpose not in PURPOSES:
        raise SeedError(f"unknown seed purpose {purpose!r}; known: {list(PURPOSES)}")
    return zlib.crc32(purpose.encode())


def world_seed(seed: int, index: int, purpose: str) -> int:
    """Independent, reproducible seed of world ``index`` drawn from ``seed`` for ``purpose``."""
    tag = purpose_tag(purpose)
    entropy = [seed, index] if purpose == "dataset" else [seed, index, tag]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])
