"""Closed-loop navigation: a simulated robot drives to goals in unseen worlds with a ``Planner``.

- ``world``: the world a run happens in (map, scene, solid obstacles, pedestrians, pairs);
- ``robot``: unicycle with limits and a pure-pursuit follower;
- ``loop``: ``navigate`` (sensing, replanning, the no-clear-path rule, how a run ends);
- ``metrics``: success, collisions and non-traversable distance per km, SPL, BARN score;
- ``benchmark``: every planner on the same pairs; ``commands``: what the CLI runs;
- ``render`` (GIF) and ``foxglove`` (MCAP with Foxglove schemas) recordings of a run.
"""

from mtgnav.navigation.loop import OUTCOMES, NavConfig, NavRun, navigate
from mtgnav.navigation.robot import MotionConfig
from mtgnav.navigation.world import NavigationError, NavWorld, Pair, WorldSettings, sample_pairs

__all__ = [
    "OUTCOMES",
    "MotionConfig",
    "NavConfig",
    "NavRun",
    "NavWorld",
    "NavigationError",
    "Pair",
    "WorldSettings",
    "navigate",
    "sample_pairs",
]
