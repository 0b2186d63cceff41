"""Compiled kernels of ``cloud_to_scan``: one pass per stage over a cloud's points, no (N,)
temporaries, and the same cells, ranges and rings as the NumPy formulation they replace.

Transcendental functions dominate a vectorised binning (``arctan2`` and ``hypot`` cost 20-40 ns
a point), so the kernels decide in cheaper terms and fall back to the exact formula only near a
boundary:

- **Ring membership** is decided on t = z / sqrt(x^2 + y^2) against tan(ring elevation +- the
  tolerance), an equivalent test since tan rises monotonically; a point whose t lies within a
  relative ``_GUARD`` of a bound takes the exact path (``hypot``, ``arctan2``, nearest ring).
- **Columns** come from an arctangent approximation good to 3e-10 rad; within 1e-5 of a column
  width of an edge the exact ``arctan2`` decides.
- **Distances** from the z axis use sqrt(x^2 + y^2); next to a threshold (the mount-height
  reach, the downward-ring test) the exact ``hypot`` decides.

The guard (1e-9 relative) is seven orders of magnitude wider than the rounding these shortcuts
differ by, so every decision equals the exact formula's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GUARD = 1e-9  # relative distance to a bound below which the exact formula decides


@njit(cache=True)
def usable_points(xyz, min_range, max_range, src, rng):
    """Scan a cloud (N, >= 3) once: its coordinate checks and the points in range.

    Fills src (N,) int64 with the indices of the points that are finite, off the origin and
    within [min_range, max_range] of it, in cloud order, and rng (N,) float64 with their
    ranges. Returns (in range, with any infinite coordinate, finite, off the origin, largest
    |coordinate| of a finite point).
    """
    n_in = n_inf = n_finite = n_nonzero = 0
    biggest = 0.0
    for i in range(xyz.shape[0]):
        x = np.float64(xyz[i, 0])
        y = np.float64(xyz[i, 1])
        z = np.float64(xyz[i, 2])
        if np.isinf(x) or np.isinf(y) or np.isinf(z):
            n_inf += 1
            continue
        if np.isnan(x) or np.isnan(y) or np.isnan(z):
            continue
        n_finite += 1
        extent = max(abs(x), abs(y), abs(z))
        biggest = max(biggest, extent)
        if extent > 0:
            n_nonzero += 1
            r = np.sqrt(x * x + y * y + z * z)
            if r >= min_range and r <= max_range:
                src[n_in] = i
                rng[n_in] = r
                n_in += 1
    return n_in, n_inf, n_finite, n_nonzero, biggest


@njit(cache=True)
def _exact_ring(x, y, z, elevations, tolerance):
    """``infer_rings`` of one point: (nearest ring, on it)."""
    el = np.arctan2(z, np.hypot(x, y))
    n = elevations.shape[0]
    if n == 1:
        ring = 0
    else:
        idx = min(max(np.searchsorted(elevations, el), 1), n - 1)
        ring = idx - 1 if abs(el - elevations[idx - 1]) <= abs(el - elevations[idx]) else idx
    return ring, abs(el - elevations[ring]) <= tolerance


@njit(cache=True)
def _search(a, v):
    """``np.searchsorted(a, v)`` (side "left") on a short ascending array, inlined."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


_TAN_PI_12 = 0.2679491924311227  # tan(15 deg)
_SQRT3 = 1.7320508075688772
_COLUMN_GUARD = 1e-5  # [columns]: nearer an edge, the exact formula decides


@njit(cache=True)
def _approx_atan2(y, x):
    """atan2(y, x) within 3e-10 rad, for a point off the origin: atan of min/max folded to
    [0, tan 15 deg] (atan t = 30 deg + atan((sqrt3 t - 1) / (t + sqrt3))), its Taylor series to
    the 13th power there."""
    ax, ay = abs(x), abs(y)
    t = min(ax, ay) / max(ax, ay)
    shift = 0.0
    if t > _TAN_PI_12:
        t = (_SQRT3 * t - 1.0) / (t + _SQRT3)
        shift = np.pi / 6
    s = t * t
    p = 1.0 / 13
    for c in (-1.0 / 11, 1.0 / 9, -1.0 / 7, 1.0 / 5, -1.0 / 3, 1.0):
        p = p * s + c
    a = shift + t * p
    if ay > ax:
        a = 0.5 * np.pi - a
    if x < 0:
        a = np.pi - a
    return -a if y < 0 else a


@njit(cache=True)
def _column(x, y, half_fov, resolution, inv):
    """floor((atan2(y, x) + half_fov) / resolution) of a point off the z axis: from
    ``_approx_atan2`` (times inv = 1 / resolution) unless within ``_COLUMN_GUARD`` of a column
    edge, where the exact ``arctan2`` and the division decide."""
    v = (_approx_atan2(y, x) + half_fov) * inv
    col = np.floor(v)
    if v - col <= _COLUMN_GUARD or col + 1.0 - v <= _COLUMN_GUARD:
        col = np.floor((np.arctan2(y, x) + half_fov) / resolution)
    return np.int64(col)


@njit(cache=True)
def infer_rings(xyz, src, rng, n_in, elevations, tolerance, bounds, share_range, ring):
    """Ring of the in-range points ``src[:n_in]`` of a cloud from their elevations.

    elevations (R,) ascending [rad]; tolerance [rad]; bounds (2R,) ascending: tan(elevation -
    tolerance), tan(elevation + tolerance) of each ring (the rings' tolerance bands must not
    overlap); rng (n_in,) the points' ranges [m]. Fills ring (n_in,) int64 with each point's
    ring, -1 off every ring. Returns (points at ranges >= share_range, of which off every ring).
    """
    n_far = n_far_off = 0
    n_bounds = bounds.shape[0]
    for k in range(n_in):
        i = src[k]
        x = np.float64(xyz[i, 0])
        y = np.float64(xyz[i, 1])
        z = np.float64(xyz[i, 2])
        h = np.sqrt(x * x + y * y)
        r = -1
        exact = h == 0.0
        if not exact:
            t = z / h
            j = _search(bounds, t)  # bounds[j - 1] < t <= bounds[j]
            lo = bounds[j - 1] if j > 0 else -np.inf
            hi = bounds[j] if j < n_bounds else np.inf
            scale = _GUARD * (1.0 + abs(t))
            if t - lo <= scale or hi - t <= scale:
                exact = True
            elif j % 2 == 1:
                r = j // 2
        if exact:
            near, on = _exact_ring(x, y, z, elevations, tolerance)
            if on:
                r = near
        ring[k] = r
        if rng[k] >= share_range:
            n_far += 1
            n_far_off += r < 0
    return n_far, n_far_off


@njit(cache=True)
def _horizontal(x, y, h, thresholds):
    """sqrt(x^2 + y^2) = ``h``, or the exact ``hypot`` when h lies near one of ``thresholds``."""
    for b in thresholds:
        if abs(h - b) <= _GUARD * (1.0 + b):
            return np.hypot(x, y)
    return h


@njit(cache=True)
def bin_cells(xyz, src, rng, ring, n_in, half_fov, resolution, n_cols, wrap, best, pick):
    """The nearest return of every cell of a range image (R * n_cols cells).

    Point k of ``src[:n_in]`` (ring[k] >= 0) falls in column floor((azimuth + half_fov) /
    resolution) (modulo n_cols with ``wrap``, else dropped outside); the first of a cell's
    nearest returns is kept. best (R * n_cols,) float64 and pick (R * n_cols,) int64 are
    workspaces, overwritten; best ends inf at empty cells, pick holds the kept k elsewhere.
    """
    best[:] = np.inf
    inv = 1.0 / resolution
    for k in range(n_in):
        r = ring[k]
        if r < 0:
            continue
        i = src[k]
        x = np.float64(xyz[i, 0])
        y = np.float64(xyz[i, 1])
        if x == 0.0 and y == 0.0:
            col = np.int64(np.floor((np.arctan2(y, x) + half_fov) / resolution))
        else:
            col = _column(x, y, half_fov, resolution, inv)
        if wrap:  # col lies within a turn of [0, n_cols): no integer division needed
            if col >= n_cols:
                col -= n_cols
            elif col < 0:
                col += n_cols
            if col < 0 or col >= n_cols:
                col %= n_cols
        elif col < 0 or col >= n_cols:
            continue
        cell = r * n_cols + col
        if rng[k] < best[cell]:
            best[cell] = rng[k]
            pick[cell] = k


@njit(cache=True)
def fill_scan(xyz, intensity, src, rng, best, pick, missing, reach, neg_tan_down, ranges,
              inten_out, ground_z):  # fmt: skip
    """Write the kept returns into a range image and gather the mount-height samples.

    ranges (C,) float32 and inten_out (C,) uint8 are filled at every kept cell (zero elsewhere);
    intensity (N,) float64 per cloud point, or empty for ``missing`` everywhere (NaN -> 0,
    rounded half to even, clipped to 0..255). ground_z gets the heights of the kept returns of
    downward beams (z < neg_tan_down * horizontal) at horizontal distances within ``reach``.
    Returns (filled cells, mount-height samples).
    """
    n_filled = n_ground = 0
    has_intensity = intensity.shape[0] > 0
    thresholds = np.array([reach[0], reach[1]])
    for cell in range(best.shape[0]):
        if best[cell] == np.inf:
            ranges[cell] = 0.0
            inten_out[cell] = 0
            continue
        k = pick[cell]
        i = src[k]
        n_filled += 1
        ranges[cell] = np.float32(rng[k])
        if has_intensity:
            v = intensity[i]
            v = 0.0 if np.isnan(v) else np.rint(v)
            inten_out[cell] = np.uint8(min(max(v, 0.0), 255.0))
        else:
            inten_out[cell] = missing
        x = np.float64(xyz[i, 0])
        y = np.float64(xyz[i, 1])
        z = np.float64(xyz[i, 2])
        h = np.sqrt(x * x + y * y)
        h = _horizontal(x, y, h, thresholds)
        line = neg_tan_down * h
        if abs(z - line) <= _GUARD * (1.0 + abs(z)):
            line = neg_tan_down * np.hypot(x, y)
        if z < line and h >= reach[0] and h <= reach[1]:
            ground_z[n_ground] = z
            n_ground += 1
    return n_filled, n_ground


@njit(cache=True)
def _select(a, n, k):
    """Partially order a[:n] in place so that a[k] is its k-th smallest value (quickselect);
    returns that value."""
    lo, hi = 0, n - 1
    while lo < hi:
        pivot = a[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return a[k]


@njit(cache=True)
def _ranked(a, n, k, hist):
    """The k-th and (k + 1)-th smallest of a[:n] (k + 1 < n), by a histogram of a's range
    (hist (B,) int64 workspace): only the values in the bins of those ranks are selected among,
    so two passes over ``a`` and a few over a handful. a[:n] is reordered."""
    lo, hi = a[0], a[0]
    for i in range(n):
        lo, hi = min(lo, a[i]), max(hi, a[i])
    if lo == hi:
        return lo, lo
    n_bins = hist.shape[0]
    scale = n_bins / (hi - lo)  # (x - lo) * scale rises with x: bins keep the values' order
    hist[:] = 0
    for i in range(n):
        hist[min(np.int64((a[i] - lo) * scale), n_bins - 1)] += 1
    below, first = 0, 0
    while below + hist[first] <= k:
        below += hist[first]
        first += 1
    last, upto = first, below + hist[first]
    while upto <= k + 1:
        last += 1
        upto += hist[last]
    m = 0
    for i in range(n):  # gather the values of bins first..last at the front
        b = min(np.int64((a[i] - lo) * scale), n_bins - 1)
        if first <= b <= last:
            a[m], a[i] = a[i], a[m]
            m += 1
    v0 = _select(a, m, k - below)
    v1 = a[k - below + 1]
    for i in range(k - below + 2, m):
        v1 = min(v1, a[i])
    return v0, v1


@njit(cache=True)
def percentile(a, n, q, hist):
    """``np.percentile(a[:n], q)`` (method "linear", no NaN) by selection (``_ranked``);
    reorders a[:n]."""
    v = (n - 1) * (q / 100.0)
    if v >= n - 1:
        top = a[0]
        for i in range(n):
            top = max(top, a[i])
        return top
    prev = np.floor(v)
    gamma = v - prev
    lo, hi = _ranked(a, n, np.int64(prev), hist)
    diff = hi - lo
    if gamma >= 0.5:
        return hi - diff * (1 - gamma)
    return lo + diff * gamma
