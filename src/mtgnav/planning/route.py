"""A coarse route to follow, as a walkway router gives one: lon/lat or map-frame polylines.

A field robot is handed a route (a GeoJSON ``LineString`` from a router over OpenStreetMap, or
a CSV of map-frame points) that is roughly right: its points may lie metres off the walkway and
miss paths. ``Route.carrot`` gives the navigator the point to steer at; what the lidar sees
decides whether it can (the route is never trusted over the paths checked against the scan).

**Geographic frames.** ``GeoOrigin`` ties the map frame to the earth: the map origin's latitude
and longitude and the yaw of the map's x axis from east (counter-clockwise, degrees; 0: x east,
y north). Conversion goes through a local tangent plane (east-north-up) at the origin on the
WGS84 ellipsoid (geodetic -> ECEF -> ENU and back, exact for the ellipsoid, altitude 0): the
plane departs from the curved ground by under a centimetre within 1 km and about 0.3 m at
2 km, ample for a route that is metres off anyway; points more than ``MAX_RANGE_M`` from the
origin are refused as a wrong origin.

**Progress and the carrot** (pure pursuit on the route). The route keeps the arc length
``progress`` [m] of the robot's projection so far; it only moves forward. Each call projects the
position onto the route within ``window`` metres ahead of the progress (nearest point); when that
point is farther than ``reach`` (the robot has left the route, e.g. round an obstacle), the
projection is searched over the whole rest of the route, so that the robot rejoins it further
on. The carrot is where the route, walked on from the progress point, first leaves the disc of
radius ``reach`` around the robot (the route's end when it ends inside); None when the progress
point itself lies beyond ``reach``. ``ahead(length)`` is the route from the progress point on
(past the carrot too), which the navigator's route critic holds the paths to.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mtgnav._io import atomic_write_json, atomic_write_text
from mtgnav.errors import MtgnavError

# WGS84 ellipsoid
_A = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)
MAX_RANGE_M = 50_000.0  # farther from the origin: a wrong origin, not a route


class RouteError(MtgnavError, ValueError):
    """A route file or value that cannot be used; the message names the file and the fault."""


def _ecef(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """ECEF (..., 3) [m] of geodetic lat/lon [deg] (...) at altitude 0."""
    la, lo = np.radians(lat), np.radians(lon)
    n = _A / np.sqrt(1.0 - _E2 * np.sin(la) ** 2)
    return np.stack(
        [n * np.cos(la) * np.cos(lo), n * np.cos(la) * np.sin(lo), n * (1 - _E2) * np.sin(la)],
        axis=-1,
    )


def _geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geodetic lat, lon [deg] (...) of ECEF points (..., 3) (Bowring's iteration)."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - _E2))
    for _ in range(5):
        n = _A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
        h = p / np.maximum(np.cos(lat), 1e-12) - n
        lat = np.arctan2(z, p * (1 - _E2 * n / (n + h)))
    return np.degrees(lat), np.degrees(lon)


def check_latlon(lat: np.ndarray, lon: np.ndarray, where: str) -> None:
    """RouteError naming ``where`` unless every lat lies in [-90, 90] and lon in [-180, 180]."""
    lat, lon = np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()):
        raise RouteError(f"{where}: a coordinate is not a finite number (NaN or inf)")
    if np.any(np.abs(lat) > 90):
        bad = float(lat[np.abs(lat) > 90].flat[0])
        raise RouteError(f"{where}: latitude {bad:g} lies outside [-90, 90] (lon/lat swapped?)")
    if np.any(np.abs(lon) > 180):
        bad = float(lon[np.abs(lon) > 180].flat[0])
        raise RouteError(f"{where}: longitude {bad:g} lies outside [-180, 180]")


@dataclass(frozen=True)
class GeoOrigin:
    """Where the map frame's origin lies on the earth: ``lat``, ``lon`` [deg] and the yaw of the
    map's x axis from east, counter-clockwise [deg] (see the module docstring)."""

    lat: float
    lon: float
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        check_latlon(np.array(self.lat), np.array(self.lon), "--origin")
        if not math.isfinite(self.yaw_deg):
            raise RouteError(f"--origin: map yaw {self.yaw_deg!r} is not a finite number")

    @classmethod
    def parse(cls, text: str) -> GeoOrigin:
        """``"LAT,LON"`` or ``"LAT,LON,YAW_DEG"`` (the CLI's ``--origin``)."""
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            values = []
        if len(values) not in (2, 3):
            raise RouteError(f"--origin {text!r}: expected 'LAT,LON' or 'LAT,LON,YAW_DEG'")
        return cls(*values)

    def _rotation(self) -> np.ndarray:
        """(2, 2) map x/y axes in east/north: column 0 is the map's x axis."""
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        return np.array([[c, -s], [s, c]])

    def to_map(self, lat: Any, lon: Any, where: str = "lat/lon") -> np.ndarray:
        """Map-frame (..., 2) [m] of geodetic ``lat``, ``lon`` [deg] (...); RouteError (naming
        ``where``) for bad values or points beyond ``MAX_RANGE_M``."""
        lat, lon = np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)
        check_latlon(lat, lon, where)
        la0, lo0 = math.radians(self.lat), math.radians(self.lon)
        d = _ecef(lat, lon) - _ecef(np.array(self.lat), np.array(self.lon))
        east = -math.sin(lo0) * d[..., 0] + math.cos(lo0) * d[..., 1]
        north = (
            -math.sin(la0) * math.cos(lo0) * d[..., 0]
            - math.sin(la0) * math.sin(lo0) * d[..., 1]
            + math.cos(la0) * d[..., 2]
        )
        en = np.stack([east, north], axis=-1)
        far = np.hypot(east, north) > MAX_RANGE_M
        if np.any(far):
            km = float(np.hypot(east, north)[far].flat[0]) / 1000
            raise RouteError(
                f"{where}: a point lies {km:.0f} km from the origin ({self.lat}, {self.lon}); "
                f"the tangent-plane conversion serves a few km: is the origin right?"
            )
        return en @ self._rotation()  # (east, north) . x-axis, . y-axis

    def to_latlon(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Geodetic lat, lon [deg] (...) of map-frame points (..., 2); inverse of ``to_map``."""
        en = np.asarray(xy, dtype=np.float64) @ self._rotation().T
        la0, lo0 = math.radians(self.lat), math.radians(self.lon)
        e, n = en[..., 0], en[..., 1]
        # ENU -> ECEF offset at the origin, then the point back on the ellipsoid (altitude 0
        # there; the tangent plane lies above it by e^2 / 2R, about 0.3 m at 2 km).
        dx = -math.sin(lo0) * e - math.sin(la0) * math.cos(lo0) * n
        dy = math.cos(lo0) * e - math.sin(la0) * math.sin(lo0) * n
        dz = math.cos(la0) * n
        xyz = _ecef(np.array(self.lat), np.array(self.lon)) + np.stack([dx, dy, dz], axis=-1)
        return _geodetic(xyz)


def _segments(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (N-1, 2) and lengths (N-1,) of a polyline's segments."""
    d = np.diff(points, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    return d / np.maximum(length, 1e-12)[:, None], length


class Route:
    """A polyline route in the map frame with forward-only progress (module docstring).

    Attributes:
        points: (N, 2) map-frame vertices [m], N >= 2, consecutive duplicates removed.
        s: (N,) arc length of each vertex [m].
        progress: arc length [m] of the robot's projection so far.
        window: how far ahead of the progress the projection looks first [m].
    """

    def __init__(self, points: np.ndarray, window: float = 15.0, where: str = "route"):
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise RouteError(f"{where}: route points must be (N, 2), got shape {pts.shape}")
        if not np.isfinite(pts).all():
            raise RouteError(f"{where}: a route point is not a finite number (NaN or inf)")
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-6
        pts = pts[keep]
        if len(pts) < 2:
            raise RouteError(f"{where}: a route needs at least 2 distinct points, got {len(pts)}")
        if not (math.isfinite(window) and window > 0):
            raise RouteError(f"{where}: the projection window must be > 0 m, got {window}")
        self.points = pts
        self.where = where
        self.window = float(window)
        self._dir, self._len = _segments(pts)
        self.s = np.concatenate([[0.0], np.cumsum(self._len)])
        self.progress = 0.0

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self.s[-1])

    def reset(self) -> None:
        """Back to the route's start (a new run)."""
        self.progress = 0.0

    def point_at(self, s: float) -> np.ndarray:
        """Map-frame point (2,) at arc length ``s`` [m] (clipped to the route)."""
        s = min(max(s, 0.0), self.length)
        return np.array([np.interp(s, self.s, self.points[:, i]) for i in range(2)])

    def project(self, position: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
        """(arc length, distance) [m] of the route point nearest ``position`` (2,) with arc
        length in [lo, hi]."""
        a, d = self.points[:-1], self._dir
        t = np.einsum("ij,ij->i", position - a, d)
        seg_s = self.s[:-1] + np.clip(t, 0.0, self._len)
        seg_s = np.clip(seg_s, lo, hi)
        seg_s = np.clip(seg_s, self.s[:-1], self.s[1:])
        ok = (self.s[1:] >= lo) & (self.s[:-1] <= hi)
        foot = a + d * (seg_s - self.s[:-1])[:, None]
        dist = np.where(ok, np.hypot(*(foot - position).T), np.inf)
        i = int(np.argmin(dist))
        return float(seg_s[i]), float(dist[i])

    def advance(self, position: np.ndarray, reach: float) -> float:
        """Move the progress forward to ``position``'s projection (module docstring); returns
        the distance [m] from ``position`` to the progress point."""
        position = np.asarray(position, dtype=np.float64)[:2]
        s, dist = self.project(position, self.progress, self.progress + self.window)
        if dist > reach:  # off the route: rejoin it anywhere further on
            s2, dist2 = self.project(position, self.progress, self.length)
            if dist2 <= reach:
                s, dist = s2, dist2
        self.progress = max(self.progress, s)
        return float(np.hypot(*(self.point_at(self.progress) - position)))

    def carrot(self, position: np.ndarray, reach: float) -> np.ndarray | None:
        """The map-frame route point (2,) to steer at from ``position`` (2,) [m]: where the route
        ahead of the progress first leaves the ``reach`` disc (the end if it ends inside), or
        None when the progress point lies beyond ``reach``. Advances the progress."""
        position = np.asarray(position, dtype=np.float64)[:2]
        if self.advance(position, reach) > reach:
            return None
        i = int(np.searchsorted(self.s, self.progress, side="right"))  # next vertex
        here = self.point_at(self.progress)
        for j in range(i, len(self.points)):
            nxt = self.points[j]
            if np.hypot(*(nxt - position)) > reach:  # leaves the disc on segment here-nxt
                d = nxt - here
                f = here - position
                a, b, c = d @ d, 2 * f @ d, f @ f - reach * reach
                u = (-b + math.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a)
                return here + min(max(u, 0.0), 1.0) * d
            here = nxt
        return self.points[-1].copy()

    def ahead(self, length: float) -> np.ndarray:
        """(M, 2) map-frame points of the route from the progress point on, ``length`` [m] of
        it (the vertices between and the end interpolated; what the route critic reads)."""
        lo, hi = self.progress, min(self.progress + max(length, 0.0), self.length)
        inner = self.points[(self.s > lo) & (self.s < hi)]
        return np.vstack([self.point_at(lo)[None], inner, self.point_at(hi)[None]])

    # --- files ---------------------------------------------------------------------------

    @classmethod
    def load(
        cls, path: str | os.PathLike, origin: GeoOrigin | None = None, window: float = 15.0
    ) -> Route:
        """A route from a GeoJSON file (``.geojson``/``.json``, lon/lat: needs ``origin``) or a
        CSV of map-frame ``x,y`` (any other suffix)."""
        path = Path(path)
        if not path.is_file():
            raise RouteError(f"--route {path}: no such file")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise RouteError(f"--route {path}: cannot be read ({e})") from None
        if path.suffix.lower() in (".geojson", ".json"):
            if origin is None:
                raise RouteError(
                    f"--route {path}: a GeoJSON route is in lon/lat; give the map's origin "
                    "(--origin LAT,LON)"
                )
            return cls(origin.to_map(*_geojson_latlon(text, path), where=str(path)), window,
                       str(path))  # fmt: skip
        return cls(_csv_points(text, path), window, str(path))

    def to_geojson(self, path: str | os.PathLike, origin: GeoOrigin) -> None:
        """Write the route as a GeoJSON Feature holding a LineString in lon/lat (atomic)."""
        lat, lon = origin.to_latlon(self.points)
        coords = [[round(float(a), 8), round(float(b), 8)] for a, b in zip(lon, lat, strict=True)]
        feature = {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords},
            "properties": {"origin": [origin.lat, origin.lon, origin.yaw_deg]},
        }
        atomic_write_json(path, feature)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the route as a CSV of map-frame ``x,y`` [m] with a header (atomic)."""
        buf = io.StringIO()
        buf.write("x,y\n")
        for x, y in self.points:
            buf.write(f"{x:.3f},{y:.3f}\n")
        atomic_write_text(path, buf.getvalue())


def _geojson_latlon(text: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """lat, lon (N,) of the LineString in a GeoJSON text (a MultiLineString's parts joined in
    order; a Feature or a FeatureCollection holding exactly one line)."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise RouteError(f"--route {path}: not JSON ({e.msg}, line {e.lineno})") from None
    geom = obj
    if isinstance(geom, dict) and geom.get("type") == "FeatureCollection":
        lines = [
            f.get("geometry")
            for f in geom.get("features") or []
            if isinstance(f, dict)
            and isinstance(f.get("geometry"), dict)
            and f["geometry"].get("type") in ("LineString", "MultiLineString")
        ]
        if len(lines) != 1:
            raise RouteError(
                f"--route {path}: the FeatureCollection holds {len(lines)} LineStrings; "
                "expected exactly one"
            )
        geom = lines[0]
    elif isinstance(geom, dict) and geom.get("type") == "Feature":
        geom = geom.get("geometry")
    kind = geom.get("type") if isinstance(geom, dict) else type(geom).__name__
    if kind == "LineString":
        parts = [geom.get("coordinates")]
    elif kind == "MultiLineString":
        parts = geom.get("coordinates")
        if not isinstance(parts, list):
            raise RouteError(f"--route {path}: the MultiLineString has no coordinate list")
    else:
        raise RouteError(f"--route {path}: the geometry is a {kind}, not a LineString")
    coords = []
    for part in parts:
        if not isinstance(part, list):
            raise RouteError(f"--route {path}: a line's coordinates are not a list")
        for c in part:
            ok = isinstance(c, list) and len(c) in (2, 3)
            ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in c)
            if not ok:
                raise RouteError(
                    f"--route {path}: coordinate {c!r} is not [lon, lat] or [lon, lat, alt]"
                )
            coords.append((float(c[0]), float(c[1])))
    if len(coords) < 2:
        raise RouteError(f"--route {path}: a route needs at least 2 points, got {len(coords)}")
    lonlat = np.asarray(coords, dtype=np.float64)
    where = f"--route {path}"
    check_latlon(lonlat[:, 1], lonlat[:, 0], where)
    return lonlat[:, 1], lonlat[:, 0]


def _csv_points(text: str, path: Path) -> np.ndarray:
    """(N, 2) map-frame points of a CSV of ``x,y`` (a header line is optional)."""
    reader = csv.reader(io.StringIO(text))
    pts = []
    for row in reader:
        n = reader.line_num
        if not row or not any(v.strip() for v in row):
            continue
        if not pts and [v.strip().lower() for v in row] == ["x", "y"]:
            continue  # the header
        if len(row) != 2:
            raise RouteError(f"--route {path}: row {n} has {len(row)} columns, expected 2 (x,y)")
        try:
            x, y = float(row[0]), float(row[1])
        except ValueError:
            raise RouteError(f"--route {path}: row {n} is not two numbers: {row}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise RouteError(f"--route {path}: row {n} is not finite: {row}")
        pts.append((x, y))
    if len(pts) < 2:
        raise RouteError(f"--route {path}: a route needs at least 2 points, got {len(pts)}")
    return np.asarray(pts)
