"""The shapes a campus is drawn from: polygons, a drawing layer (``Canvas``), roads, rotated
rectangles, building footprints and path nodes, and the small grid and angle helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from PIL import Image, ImageDraw


def segment_polygon(p0: np.ndarray, p1: np.ndarray, width: float) -> np.ndarray:
    """Corners (4, 2) of the flat-ended band of ``width`` [m] centred on segment p0-p1."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    d = p1 - p0
    n = math.hypot(d[0], d[1])
    d = d / n if n > 0 else np.array([1.0, 0.0])
    off = np.array([-d[1], d[0]]) * (width / 2)
    return np.stack([p0 + off, p1 + off, p1 - off, p0 - off])


def rectangle_polygon(centre: np.ndarray, size: tuple[float, float], angle: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle of ``size`` = (along, across) [m] turned by ``angle`` [rad]."""
    hx, hy = size[0] / 2, size[1] / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(angle), math.sin(angle)
    return np.asarray(centre, dtype=np.float64) + turn(local, c, s)


def turn(local: np.ndarray, c: float, s: float) -> np.ndarray:
    """Points (N, 2) turned by the angle of cosine ``c`` and sine ``s``, written out rather than
    a matrix product: BLAS may fuse or reorder it by CPU, and the map must not depend on that."""
    x, y = local[:, 0], local[:, 1]
    return np.stack([x * c - y * s, x * s + y * c], axis=-1)


def inset(px: np.ndarray, d: float) -> np.ndarray:
    """Move every edge of a convex polygon (N, 2) inwards by ``d``; unchanged if that fails."""
    px = px[np.any(np.abs(px - np.roll(px, -1, axis=0)) > 1e-9, axis=1)]
    if len(px) < 3:
        return px
    e = np.roll(px, -1, axis=0) - px  # edge i runs from vertex i to vertex i + 1
    area2 = np.sum(px[:, 0] * np.roll(px[:, 1], -1) - np.roll(px[:, 0], -1) * px[:, 1])
    n = (
        np.stack([-e[:, 1], e[:, 0]], axis=-1)
        * (np.sign(area2) / np.linalg.norm(e, axis=1))[:, None]
    )
    c = (n * px).sum(axis=1) + d  # offset edge i: n_i . p = c_i
    a = np.stack([np.roll(n, 1, axis=0), n], axis=1)  # vertex i lies on edges i - 1 and i
    b = np.stack([np.roll(c, 1), c], axis=1)
    if np.any(np.abs(np.linalg.det(a)) < 1e-9):
        return px
    out = np.linalg.solve(a, b[..., None])[..., 0]
    shrunk = np.sum(out[:, 0] * np.roll(out[:, 1], -1) - np.roll(out[:, 0], -1) * out[:, 1])
    return out if shrunk * area2 > 0 else px


class Canvas:
    """A boolean layer (H, W) on a map grid, drawn with map-frame shapes [m].

    PIL's pixel (i, j) spans [i, i+1) x [j, j+1) like a map cell, so map-frame points only need
    shifting and scaling, and image row j is map row j (y northwards): no flip. PIL fills every
    pixel an outline touches, so shapes are shrunk slightly first (polygons by 1/3 pixel, discs
    by 1/2 pixel in radius): the filled cells then match the cells whose centres lie inside
    without bias in area.
    """

    def __init__(
        self, shape: tuple[int, int], resolution: float, origin: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        self.shape = shape
        self.resolution = resolution
        self.origin = np.asarray(origin, dtype=np.float64)
        self._img = Image.new("1", (shape[1], shape[0]))
        self._draw = ImageDraw.Draw(self._img)

    def _px(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=np.float64) - self.origin) / self.resolution

    def polygon(self, xy: np.ndarray) -> None:
        """Fill the convex polygon with vertices (N, 2) [m]."""
        px = inset(self._px(xy).reshape(-1, 2), 1.0 / 3.0)
        self._draw.polygon([tuple(p) for p in px.tolist()], fill=1)

    def disc(self, centre: np.ndarray, radius: float) -> None:
        """Fill the disc of ``radius`` [m] about ``centre`` (2,)."""
        x, y = self._px(centre)
        r = max(radius / self.resolution - 0.5, 0.0)
        self._draw.ellipse([x - r, y - r, x + r, y + r], fill=1)

    def segment(self, p0: np.ndarray, p1: np.ndarray, width: float, round_ends: bool = True):
        """Fill the band of ``width`` [m] along p0-p1, with round ends so that joints close."""
        self.polygon(segment_polygon(p0, p1, width))
        if round_ends:
            self.disc(p0, width / 2)
            self.disc(p1, width / 2)

    def mask(self) -> np.ndarray:
        """The layer as an (H, W) bool array, row = y."""
        return np.asarray(self._img, dtype=bool)


def block_any(mask: np.ndarray, k: int) -> np.ndarray:
    """Coarsen a bool grid (H, W) by ``k``: True where any cell of a k x k block is True."""
    if k == 1:
        return mask.copy()
    h, w = mask.shape
    pad = np.zeros((-(-h // k) * k, -(-w // k) * k), dtype=bool)
    pad[:h, :w] = mask
    return pad.reshape(pad.shape[0] // k, k, pad.shape[1] // k, k).any(axis=(1, 3))


def angle_gap(headings: list[float], x: float) -> float:
    """Smallest angle [rad] between heading x and any of ``headings`` (pi when none)."""
    return min(
        (abs((h - x + math.pi) % (2 * math.pi) - math.pi) for h in headings), default=math.pi
    )


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


@dataclass
class Road:
    """A straight road from ``p0`` along unit ``d`` for ``length`` [m]; side 0 is the left."""

    p0: np.ndarray
    d: np.ndarray
    length: float
    width: float
    curb: float
    verge: np.ndarray  # (2,) grass strip between curb and sidewalk, left / right [m]
    walk: np.ndarray  # (2,) sidewalk width, left / right [m]

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.d[1], self.d[0]])

    def at(self, u, v) -> np.ndarray:
        """Map-frame points (..., 2) at distance u along and v left of the centre line [m]."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        return self.p0 + u[..., None] * self.d + v[..., None] * self.normal

    def outer(self, side: int) -> float:
        """Distance from the centre line to the lawn edge of the sidewalk on ``side`` [m]."""
        return self.width / 2 + self.curb + self.verge[side] + self.walk[side]


class Rect(NamedTuple):
    """A rotated rectangle: centre [m], size (along, across) [m], angle [rad]."""

    centre: np.ndarray
    size: tuple[float, float]
    angle: float

    def grown(self, margin: float) -> Rect:
        """The rectangle with every side pushed out by ``margin`` [m]."""
        return Rect(self.centre, (self.size[0] + 2 * margin, self.size[1] + 2 * margin), self.angle)

    def polygon(self) -> np.ndarray:
        return rectangle_polygon(self.centre, self.size, self.angle)

    def points(self, step: float) -> np.ndarray:
        """A lattice of points (N, 2) covering the rectangle at spacing ``step`` [m]."""
        a = np.linspace(-self.size[0] / 2, self.size[0] / 2, int(self.size[0] / step) + 2)
        b = np.linspace(-self.size[1] / 2, self.size[1] / 2, int(self.size[1] / step) + 2)
        la, lb = (g.ravel() for g in np.meshgrid(a, b))
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.stack([la * c - lb * s, la * s + lb * c], axis=-1) + self.centre


def footprint(
    centre: np.ndarray,
    a: float,
    b: float,
    angle: float,
    wing: tuple[float, float, float, float] | None,
    longest: float,
) -> list[Rect]:
    """Footprint of a building: an a x b [m] block, plus for an L shape a wing (length and width
    as fractions of b and a, corner signs) that keeps the overall extent within ``longest``."""
    rects = [Rect(centre, (a, b), angle)]
    if wing is None:
        return rects
    wing_len, wing_w = min(wing[0] * b, longest - b), wing[1] * a
    if wing_len < 5.0 or wing_w < 4.0:
        return rects
    local = np.array([wing[2] * (a - wing_w) / 2, wing[3] * (b + wing_len - 1.0) / 2])
    c, s = math.cos(angle), math.sin(angle)
    wc = centre + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    return rects + [Rect(wc, (wing_w, wing_len + 1.0), angle)]


class Node(NamedTuple):
    """A lawn path end: position [m], group (nodes of a group are already joined), the link
    (start [m], width [m]) drawn into a sidewalk when a path uses the node, and whether it is a
    free lawn point (a hub) that paths should pass through rather than end at."""

    xy: np.ndarray
    group: int
    stub: tuple[np.ndarray, float] | None
    hub: bool
