"""Evaluation: the paper's metrics, one generator interface, classical peers, harness, figures.

Importing the package registers the built-in generators (``peers``) with ``make_generator``.
"""

from mtgnav.evaluation import learned as _learned  # noqa: F401  (registers mtg, mtg1, ...)
from mtgnav.evaluation import peers as _peers  # noqa: F401  (registers the built-ins)
