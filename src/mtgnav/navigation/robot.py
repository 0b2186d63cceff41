"""The simulated robot's body and local follower, as the closed loop names them: the shared
vehicle of ``mtgnav.simulation.vehicle`` (one unicycle and one follower for the data drives and
the closed loop; see that module and ``docs/vehicle.md``).

``MotionConfig`` is ``VehicleConfig`` (``NavConfig.motion`` and its YAML keys load as before);
the closed loop runs the follower with its defaults: a lookahead that shrinks with speed, turns
in place until aligned, stops and turns at corners, so that the robot's disc stays on the path.
"""

from __future__ import annotations

from mtgnav.simulation.vehicle import (
    Pursuit,
    VehicleConfig,
    arc_length,
    pursuit_command,
    step,
    turn_command,
    wrap,
)

MotionConfig = VehicleConfig

__all__ = [
    "MotionConfig",
    "Pursuit",
    "VehicleConfig",
    "arc_length",
    "pursuit_command",
    "step",
    "turn_command",
    "wrap",
]
