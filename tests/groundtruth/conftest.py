"""Hand-made worlds for the ground-truth tests, described in the robot frame of a pose."""

from __future__ import annotations

import numpy as np
import pytest

from mtgnav.world import Cls, SemanticMap, to_robot_frame


def scene(
    rects: list[tuple[float, float, float, float, Cls]],
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    base: Cls = Cls.GRASS,
    half: float = 35.0,
    res: float = 0.1,
) -> SemanticMap:
    """Map around ``pose`` where each (x0, x1, y0, y1, cls) box of the robot frame has ``cls``.

    Later boxes paint over earlier ones. The map is axis-aligned in the map frame, so a pose
    with a yaw rasterises the boxes rotated.
    """
    n = int(round(2 * half / res))
    origin = (pose[0] - half, pose[1] - half)
    c = (np.arange(n) + 0.5) * res
    xy = np.stack(np.broadcast_arrays(origin[0] + c[None, :], origin[1] + c[:, None]), -1)
    local = to_robot_frame(xy, np.asarray(pose, dtype=np.float64))
    cls = np.full((n, n), int(base), dtype=np.uint8)
    for x0, x1, y0, y1, v in rects:
        inside = (local[..., 0] >= x0) & (local[..., 0] < x1)
        inside &= (local[..., 1] >= y0) & (local[..., 1] < y1)
        cls[inside] = int(v)
    return SemanticMap(cls, res, origin, "scene")


@pytest.fixture
def make_scene():
    """The ``scene`` builder."""
    return scene
