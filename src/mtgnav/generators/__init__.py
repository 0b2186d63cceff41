"""Trajectory generators behind one interface: the ``Generated`` output, the registry, the
``EvalFrame`` passed around, the classical peers (geometric, library, straight, random, oracle)
and the privileged navigation planners (beeline, map-oracle).

``registry`` is the one list of names; a generator's module is imported only when it is built
(``api.make_generator``), so importing this package loads none of them.
"""
