"""A simulated Velodyne VLP-16: organised range and intensity images raycast into a ``Scene``.

All rings of one column share the column's horizontal direction, so each column is one 2D DDA
walk over the scene's cells (coarse blocks first, skipped when no unfinished ring can reach
their columns or canopy), testing the rings against each cell's ground, solid column and canopy
slab with exact entry and exit distances. People are vertical cylinders intersected analytically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mtgnav.config import ConfigError
from mtgnav.sensors.scan import Scan
from mtgnav.spec import SensorSpec
from mtgnav.world.scene import Scene

_BIG = 1e30  # "no hit" distance
# No kernel here is compiled with fastmath: it lets LLVM fuse and reorder float operations as the
# host CPU allows, so the same scan could differ in its last bits from one machine to another (and a
# dataset's id with it). Each column is traced on its own, so the thread count changes nothing.


@dataclass
class LidarConfig:
    """Error and intensity model of the simulated lidar; the beam layout, mount height and
    ranges are the ``SensorSpec``'s.

    Intensity = reflectivity * (1 - incidence_weight * (1 - cos incidence))
    * (1 - range_falloff * range / max_range) + noise.
    """

    range_noise_std: float = 0.015  # [m]
    dropout: float = 0.005  # share of returns randomly lost
    intensity_noise_std: float = 2.0
    incidence_weight: float = 0.5
    range_falloff: float = 0.2

    def __post_init__(self) -> None:
        for name in ("range_noise_std", "intensity_noise_std"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"LidarConfig.{name} must be finite and >= 0, got {v}")
        if not (0 <= self.dropout < 1):
            raise ConfigError(f"LidarConfig.dropout must lie in [0, 1), got {self.dropout}")
        if not (0 <= self.incidence_weight <= 1):
            raise ConfigError(
                f"LidarConfig.incidence_weight must lie in [0, 1], got {self.incidence_weight}"
            )
        if not (0 <= self.range_falloff < 1):
            raise ConfigError(
                f"LidarConfig.range_falloff must lie in [0, 1), got {self.range_falloff}"
            )


class Lidar:
    """Scans a ``Scene`` from a robot pose with the beams, mount height and ranges of
    ``sensor`` and the error model of ``cfg``."""

    def __init__(self, sensor: SensorSpec, cfg: LidarConfig | None = None) -> None:
        self.sensor = sensor
        self.cfg = cfg or LidarConfig()
        self.geometry = sensor.geometry()
        el = self.geometry.elevations
        self._tan, self._cos, self._sin = np.tan(el), np.cos(el), np.sin(el)

    def scan(
        self,
        scene: Scene,
        pose: np.ndarray,
        people: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
        stamp: float = 0.0,
    ) -> Scan:
        """One sweep from ``pose`` = (x, y, yaw) in the map frame.

        The sensor sits ``mount_height`` above the ground under the robot, heading ``yaw``.
        ``people``: (P, 4) map-frame cylinders (x, y, radius, height [m]) standing on the ground.
        Ranges are 0 where a beam gives no return (nothing hit within max_range, off the map,
        closer than min_range, or dropped out). ``rng`` draws all noise; None means unseeded.
        """
        cfg, sensor = self.cfg, self.sensor
        rng = rng if rng is not None else np.random.default_rng()
        x, y, yaw = (float(v) for v in pose)
        sz = float(scene.ground_at(np.array([x, y]))) + sensor.mount_height
        cyl = self._cylinders(scene, people)
        r, w = self.geometry.shape
        dist = np.empty((r, w), dtype=np.float32)
        refl = np.empty((r, w), dtype=np.float32)
        cosi = np.empty((r, w), dtype=np.float32)
        layers = (
            scene.ground_z, scene.solid_top, scene.canopy_bottom, scene.canopy_top, scene.top,
            scene.ground_refl, scene.solid_refl, scene.canopy_refl,
        )  # fmt: skip
        blocks = (scene.block_max, scene.block_column_max, scene.block_canopy_min)
        grid = (scene.block, scene.resolution, scene.origin[0], scene.origin[1], scene.max_height)
        beams = (self.geometry.azimuths + yaw, self._tan, self._cos, self._sin)
        _cast(layers, blocks, grid, (x, y, sz), beams, sensor.max_range, cyl, scene.person_refl,
              dist, refl, cosi)  # fmt: skip
        # The noise is drawn as before (same calls, same order), so a seed gives the same scan.
        noise = rng.normal(0.0, cfg.range_noise_std, (r, w)) if cfg.range_noise_std else None
        drop = rng.random((r, w))
        inten_noise = rng.normal(0.0, cfg.intensity_noise_std, (r, w))
        ranges = np.empty((r, w), dtype=np.float32)
        intensity = np.empty((r, w), dtype=np.uint8)
        gains = (cfg.dropout, cfg.incidence_weight, cfg.range_falloff)
        _finish(dist, refl, cosi, noise if noise is not None else _NO_NOISE, drop, inten_noise,
                (sensor.min_range, sensor.max_range), gains, ranges, intensity)  # fmt: skip
        return Scan(ranges=ranges, intensity=intensity, geometry=self.geometry, stamp=stamp)

    @staticmethod
    def _cylinders(scene: Scene, people: np.ndarray | None) -> np.ndarray:
        """(P, 4) people -> (P, 5) x, y, radius, z bottom, z top [m], standing on the ground."""
        if people is None or np.size(people) == 0:
            return np.zeros((0, 5), dtype=np.float64)
        p = np.asarray(people, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 4 or not np.all(np.isfinite(p)) or np.any(p[:, 2:] <= 0):
            raise ValueError(
                f"people must be a (P, 4) array of finite (x, y, radius > 0, height > 0), "
                f"got shape {p.shape}"
            )
        zb = scene.ground_at(p[:, :2])
        return np.ascontiguousarray(np.column_stack([p[:, :3], zb, zb + p[:, 3]]))


_NO_NOISE = np.zeros((0, 0))


@njit(cache=True)
def _finish(dist, refl, cosi, noise, drop, inten_noise, limits, gains, ranges, intensity):
    """The error model on raycast images (R, W), in one pass: ranges (R, W) float32 [m, 0 = no
    return] and intensity (R, W) uint8.

    noise (R, W) float64 range noise, or (0, 0) for none; drop (R, W) uniform draws (a return
    is lost below ``dropout``); inten_noise (R, W) float64. limits: (min_range, max_range) [m];
    gains: (dropout, incidence_weight, range_falloff). Written out, operation for operation, as
    the NumPy expressions it replaces (float32 where they were: NumPy casts a Python float to
    an array's float32), so the bytes are the same; compiled without fastmath for that.
    """
    min_r, max_r = limits
    dropout, incidence_weight, range_falloff = gains
    one = np.float32(1.0)
    w_inc, w_fall, max_r32 = (
        np.float32(incidence_weight),
        np.float32(range_falloff),
        np.float32(max_r),
    )
    noisy_range = noise.shape[0] > 0
    for i in range(dist.shape[0]):
        for j in range(dist.shape[1]):
            d = dist[i, j]
            if noisy_range:
                noisy = np.float64(d) + noise[i, j]
                keep = d > 0 and noisy >= min_r and noisy <= max_r
                value = np.float32(noisy)
            else:
                keep = d > 0 and d >= np.float32(min_r) and d <= np.float32(max_r)
                value = d
            keep = keep and drop[i, j] >= dropout
            incidence = one - w_inc * (one - cosi[i, j])
            gain = incidence * (one - w_fall * d / max_r32)
            inten = np.rint(np.float64(refl[i, j] * gain) + inten_noise[i, j])
            ranges[i, j] = value if keep else np.float32(0.0)
            intensity[i, j] = np.uint8(min(max(inten, 1.0), 255.0)) if keep else np.uint8(0)


@njit(parallel=True, cache=True)
def _cast(layers, blocks, grid, sensor, beams, max_range, cyl, cyl_refl, dist, refl, cosi):
    """Raycast every column (prange); fills dist (range [m], 0 if none), refl and cosi (R, W).

    layers: the scene's (H, W) arrays, ground_z to canopy_refl with ``top`` after canopy_top;
    blocks: its block maxima; grid: (block, resolution, origin x, origin y, max height);
    sensor: (x, y, z) [m]; beams: (map-frame azimuths (W,), tan, cos, sin of elevations (R,)).
    """
    heading, tan_el, cos_el, sin_el = beams
    rings = (tan_el, cos_el, sin_el)
    n_rings = tan_el.shape[0]
    s_lim = max_range * cos_el.max()
    # Per-column scratch rows, allocated once per scan rather than once per column.
    scratch = np.empty((heading.shape[0], 3, n_rings))
    finished = np.empty((heading.shape[0], n_rings), dtype=np.bool_)
    for j in prange(heading.shape[0]):
        cx = np.cos(heading[j])
        cy = np.sin(heading[j])
        hit_s, hit_r, hit_c = scratch[j, 0], scratch[j, 1], scratch[j, 2]
        hit_s[:] = _BIG
        hit_r[:] = 0.0
        hit_c[:] = 1.0
        hits = (hit_s, hit_r, hit_c)
        done = finished[j]
        done[:] = False
        _trace(layers, blocks, grid, sensor, cx, cy, rings, s_lim, hits, done)
        _hit_cylinders(cyl, cyl_refl, sensor, cx, cy, rings, hits)
        for i in range(n_rings):
            t = hit_s[i] / cos_el[i]
            if hit_s[i] < _BIG and t <= max_range:
                dist[i, j] = t
                refl[i, j] = hit_r[i]
                cosi[i, j] = hit_c[i]
            else:
                dist[i, j] = 0.0
                refl[i, j] = 0.0
                cosi[i, j] = 1.0


@njit(cache=True)
def _trace(layers, blocks, grid, sensor, cx, cy, rings, s_lim, hits, done):
    """Walk one column's horizontal line (unit (cx, cy)) through the grid, coarse blocks first.

    Distances s are horizontal [m]; ring i is at z = sz + tan_el[i] * s. Fills the nearest map
    hit of each ring into hit_s (horizontal distance), hit_r (reflectivity), hit_c (cosine of
    incidence); rings without a hit keep hit_s = _BIG. done (R,) all False: which rings have
    finished (scratch).
    """
    ground, solid, cbot, ctop, top, grefl, srefl, crefl = layers
    block_max, block_column_max, block_canopy_min = blocks
    block, res, ox, oy, zmax = grid
    sx, sy, sz = sensor
    tan_el, cos_el, sin_el = rings
    hit_s, hit_r, hit_c = hits
    n_rings = tan_el.shape[0]
    h, w = top.shape
    hb, wb = block_max.shape
    pu = (sx - ox) / res  # continuous column / row coordinates of the sensor
    pv = (sy - oy) / res
    du = cx / res
    dv = cy / res
    # clip the walk to the map rectangle [0, w] x [0, h]
    s0 = 0.0
    s_end = s_lim
    axis = -1  # axis of the cell face the walk entered through (0: x face, 1: y face)
    if du > 1e-12 or du < -1e-12:
        a = -pu / du
        b = (w - pu) / du
        if a > b:
            a, b = b, a
        if a > s0:
            s0 = a
            axis = 0
        s_end = min(s_end, b)
    elif pu < 0 or pu >= w:
        return
    if dv > 1e-12 or dv < -1e-12:
        a = -pv / dv
        b = (h - pv) / dv
        if a > b:
            a, b = b, a
        if a > s0:
            s0 = a
            axis = 1
        s_end = min(s_end, b)
    elif pv < 0 or pv >= h:
        return
    if s_end <= s0:
        return
    inv_du = 1.0 / du if du != 0.0 else 0.0
    inv_dv = 1.0 / dv if dv != 0.0 else 0.0
    step_u = 1 if du > 0 else -1
    step_v = 1 if dv > 0 else -1
    off_u = 1 if du > 0 else 0
    off_v = 1 if dv > 0 else 0
    col = min(max(int(np.floor(pu + s0 * du)), 0), w - 1)
    row = min(max(int(np.floor(pv + s0 * dv)), 0), h - 1)
    bj = col // block
    bi = row // block
    if s0 > 0.0:  # entering from off the map: rings already below the ground are lost there
        for i in range(n_rings):
            done[i] = sz + tan_el[i] * s0 < ground[row, col]
    lo = 0  # lowest unfinished ring
    while lo < n_rings and done[lo]:
        lo += 1
    if lo >= n_rings:
        return
    s = s0
    while True:
        sbu = ((bj + off_u) * block - pu) * inv_du if du != 0.0 else _BIG
        sbv = ((bi + off_v) * block - pv) * inv_dv if dv != 0.0 else _BIG
        sb1 = min(sbu, sbv, s_end)
        limits = (block_max[bi, bj], block_column_max[bi, bj], block_canopy_min[bi, bj])
        if _block_may_hit(tan_el, done, lo, sz, s, sb1, limits):
            c_lo = bj * block
            c_hi = min(c_lo + block, w) - 1
            r_lo = bi * block
            r_hi = min(r_lo + block, h) - 1
            col = min(max(int(np.floor(pu + s * du)), c_lo), c_hi)
            row = min(max(int(np.floor(pv + s * dv)), r_lo), r_hi)
            sc = s
            ax = axis
            while True:
                scu = ((col + off_u) - pu) * inv_du if du != 0.0 else _BIG
                scv = ((row + off_v) - pv) * inv_dv if dv != 0.0 else _BIG
                sc1 = min(scu, scv, sb1)
                t_cell = top[row, col]
                k = tan_el[lo]
                i = lo if min(sz + k * sc, sz + k * sc1) <= t_cell else n_rings
                g = ground[row, col]
                st = solid[row, col]
                col_top = max(g, st)
                cb = cbot[row, col]
                ct = ctop[row, col]
                while i < n_rings:
                    if done[i]:
                        i += 1
                        continue
                    k = tan_el[i]
                    z0 = sz + k * sc
                    z1 = sz + k * sc1
                    zlo = min(z0, z1)
                    if zlo > t_cell:
                        break  # rings are sorted by elevation: higher ones pass too
                    if zlo >= col_top and (ct <= cb or max(z0, z1) < cb):
                        i += 1
                        continue  # passes between the column and the canopy
                    best = _BIG
                    face = 0  # 1: side of the column, 2: top of the column, 3: canopy
                    if z0 < col_top:
                        best = sc
                        face = 1
                    elif k < 0 and z1 < col_top:
                        best = (col_top - sz) / k
                        face = 2
                    if ct > cb:
                        sh = _BIG
                        if cb <= z0 <= ct:
                            sh = sc
                        elif z0 > ct and k < 0 and z1 < ct:
                            sh = (ct - sz) / k
                        elif z0 < cb and k > 0 and z1 > cb:
                            sh = (cb - sz) / k
                        if sh < best:
                            best = sh
                            face = 3
                    if face:
                        done[i] = True
                        hit_s[i] = best
                        if face == 3:
                            hit_r[i] = crefl[row, col]
                            hit_c[i] = 1.0  # foliage scatters diffusely
                        else:
                            hit_r[i] = srefl[row, col] if st > g else grefl[row, col]
                            if face == 2:
                                hit_c[i] = abs(sin_el[i])
                            elif ax == 0:
                                hit_c[i] = cos_el[i] * abs(cx)
                            elif ax == 1:
                                hit_c[i] = cos_el[i] * abs(cy)
                        while lo < n_rings and done[lo]:
                            lo += 1
                    i += 1
                if lo >= n_rings or sc1 >= sb1:
                    break
                if scu < scv:
                    col += step_u
                    sc = scu
                    ax = 0
                else:
                    row += step_v
                    sc = scv
                    ax = 1
                if col < c_lo or col > c_hi or row < r_lo or row > r_hi:
                    break
            if lo >= n_rings:
                return
        if sb1 >= s_end:
            return
        if sbu < sbv:
            bj += step_u
            s = sbu
            axis = 0
        else:
            bi += step_v
            s = sbv
            axis = 1
        if bj < 0 or bj >= wb or bi < 0 or bi >= hb:
            return
        k = tan_el[lo]
        if k >= 0 and sz + k * s > zmax:
            return  # every unfinished ring now climbs above the highest surface


@njit(cache=True)
def _block_may_hit(tan_el, done, lo, sz, s0, s1, limits):
    """Whether an unfinished ring can hit a block it crosses over horizontal distances [s0, s1].

    limits: the block's (highest surface, highest column top, lowest canopy bottom) [m].
    Rings are sorted by elevation, so if the lowest unfinished ring ``lo`` passes above every
    column, only rings reaching up to the lowest canopy bottom but not above the top can hit.
    """
    top_max, column_max, canopy_min = limits
    k = tan_el[lo]
    zlo = sz + k * (s1 if k < 0 else s0)
    if zlo > top_max:
        return False
    if zlo <= column_max:
        return True
    for i in range(lo, tan_el.shape[0]):
        if done[i]:
            continue
        k = tan_el[i]
        if sz + k * (s1 if k < 0 else s0) > top_max:
            return False
        if sz + k * (s0 if k < 0 else s1) >= canopy_min:
            return True
    return False


@njit(cache=True)
def _hit_cylinders(cyl, cyl_refl, sensor, cx, cy, rings, hits):
    """Replace each ring's hit by the nearest hit on the cylinders (P, 5) when that is nearer."""
    sx, sy, sz = sensor
    tan_el, cos_el, sin_el = rings
    hit_s, hit_r, hit_c = hits
    for p in range(cyl.shape[0]):
        wx = sx - cyl[p, 0]
        wy = sy - cyl[p, 1]
        rad = cyl[p, 2]
        b = cx * wx + cy * wy
        disc = b * b - (wx * wx + wy * wy - rad * rad)
        if disc <= 0.0:
            continue
        sq = np.sqrt(disc)
        s_in = -b - sq
        s_out = -b + sq
        if s_in <= 0.0:
            continue  # the sensor is inside or past the cylinder
        zb = cyl[p, 3]
        zt = cyl[p, 4]
        cos_side = abs(cx * (wx + s_in * cx) + cy * (wy + s_in * cy)) / rad
        for i in range(tan_el.shape[0]):
            k = tan_el[i]
            z_in = sz + k * s_in
            s = _BIG
            c = 1.0
            if zb <= z_in <= zt:
                s = s_in
                c = cos_el[i] * cos_side
            elif z_in > zt and k < 0 and sz + k * s_out < zt:
                s = (zt - sz) / k
                c = abs(sin_el[i])
            if s < hit_s[i]:
                hit_s[i] = s
                hit_r[i] = cyl_refl
                hit_c[i] = c
