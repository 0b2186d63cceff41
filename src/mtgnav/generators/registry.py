"""The one list of generator names: each entry says where its factory lives (imported on first
use, so that naming a generator loads nothing), what it needs besides the observation, and the
default lists it belongs to.

Needs (``Entry.needs``):

- ``"frame"``: the evaluation frame's ground truth (Table I's oracle row; no planner has it);
- ``"map"``: the true map of the world (the navigation oracle; simulation only);
- ``"goal"``: the robot's map-frame pose and goal before each plan (``Privileged.observe``).

Default lists (``Entry.lists``): ``"table"`` (``mtgnav eval`` without --generator),
``"navigation"`` (``mtgnav navigate benchmark``), ``"quick"`` (``navigate benchmark --quick``)
and ``"quickstart"`` (the peers ``mtgnav quickstart`` evaluates beside the shipped models).
"""

from __future__ import annotations

from dataclasses import dataclass

NEEDS = ("frame", "map", "goal")
LISTS = ("table", "navigation", "quick", "quickstart")


@dataclass(frozen=True)
class Entry:
    """A registered generator.

    Attributes:
        name: what a user types (``--generator``, ``--planner``, ``make_generator``).
        factory: ``"module:Class"``; ``Class.registered(name, task=, sensor=, [world=,]
            **kwargs)`` builds it (the module is imported then, not before).
        label: the navigation table's row label.
        needs: a subset of ``NEEDS``.
        shipped: learned weights shipped in ``mtgnav/assets/checkpoints/<name>``.
        lists: the default lists (``LISTS``) the generator is in.
    """

    name: str
    factory: str
    label: str
    needs: frozenset[str] = frozenset()
    shipped: bool = False
    lists: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if not set(self.needs) <= set(NEEDS) or not set(self.lists) <= set(LISTS):
            raise ValueError(f"generator {self.name!r}: needs {set(self.needs)}, lists "
                             f"{set(self.lists)}; known: {NEEDS}, {LISTS}")  # fmt: skip


_SHIPPED = "mtgnav.models.generator:LearnedGenerator"
_PEERS = "mtgnav.generators.peers:"
_PRIVILEGED = "mtgnav.generators.privileged:"
_TABLE, _NAV, _QUICK, _QS = "table", "navigation", "quick", "quickstart"

# fmt: off
ENTRIES: tuple[Entry, ...] = (
    Entry("mtg", _SHIPPED, "MTG", shipped=True, lists=frozenset({_TABLE, _NAV})),
    Entry("mtg1", _SHIPPED, "MTG^1 (no attention)", shipped=True,
          lists=frozenset({_TABLE})),
    Entry("dlow", _SHIPPED, "DLOW", shipped=True, lists=frozenset({_TABLE})),
    Entry("cvae", _SHIPPED, "CVAE", shipped=True, lists=frozenset({_TABLE})),
    Entry("geometric", _PEERS + "GeometricPeer", "geometric (lidar map-then-plan)",
          lists=frozenset(LISTS)),
    Entry("library", _PEERS + "LibraryPeer", "library (41 arcs)", lists=frozenset(LISTS)),
    Entry("straight", _PEERS + "StraightPeer", "straight ahead",
          lists=frozenset({_TABLE, _QS})),
    Entry("random", _PEERS + "RandomPeer", "random", lists=frozenset({_TABLE, _QS})),
    Entry("oracle", _PEERS + "OracleGenerator", "ground truth of the frame (oracle)",
          needs=frozenset({"frame"})),
    Entry("beeline", _PRIVILEGED + "StraightToGoal", "straight to the goal",
          needs=frozenset({"goal"}), lists=frozenset({_QUICK})),
    Entry("map-oracle", _PRIVILEGED + "GroundTruthOracle", "ground truth (oracle)",
          needs=frozenset({"map", "goal"}), lists=frozenset({_NAV, _QUICK})),
)
# fmt: on
"""Every built-in generator, in the order the default lists and tables give them."""

CHECKPOINT_LOADER = "mtgnav.models.generator:load_learned"
"""``"module:attribute"`` of ``loader(path, task=, sensor=, **kwargs)`` for checkpoint folders."""

BY_NAME: dict[str, Entry] = {e.name: e for e in ENTRIES}
if len(BY_NAME) != len(ENTRIES):
    raise ValueError("a generator name is registered twice")


def entry(name: str) -> Entry | None:
    """The entry registered as ``name`` (None: not a registered name, e.g. a checkpoint path)."""
    return BY_NAME.get(name)


def names(list_name: str | None = None) -> list[str]:
    """Registered names in registry order: all, or those in the default list ``list_name``."""
    if list_name is not None and list_name not in LISTS:
        raise ValueError(f"unknown default list {list_name!r}; known: {LISTS}")
    return [e.name for e in ENTRIES if list_name is None or list_name in e.lists]


def navigation_rows() -> list[str]:
    """The navigation benchmark's default rows: its planners, the first also with the degraded
    route (``"mtg+route"``)."""
    first, *rest = names(_NAV)
    return [first, f"{first}+route", *rest]


def evaluation_names() -> list[str]:
    """Names that run on evaluation frames (all but the navigation planners, which need the
    map or the goal)."""
    return [e.name for e in ENTRIES if not e.needs & {"map", "goal"}]


def shipped_names() -> tuple[str, ...]:
    """Names of the generators with shipped weights (also the training presets)."""
    return tuple(e.name for e in ENTRIES if e.shipped)


def label(name: str) -> str:
    """The row label of ``name`` (the name itself for a checkpoint)."""
    e = BY_NAME.get(name)
    return e.label if e is not None else name
