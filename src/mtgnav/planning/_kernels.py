"""Compiled kernels of the safety check: the visible obstacles of an observation in one pass per
stage over its returns, and path samples tested against obstacle points bucketed by grid cell.

They compute what ``generators.perception`` (``scan_points``, ``local_ground``) and a KD-tree
query compute, operation for operation in the same floating-point order, so the obstacles and
the hits are the same; the one shortcut (sqrt(x^2 + y^2) for ``hypot`` in the ground radius
test) defers to ``hypot`` within a relative 1e-9 of the radius.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mtgnav.sensors._binning import percentile

_GUARD = 1e-9


@njit(cache=True)
def _cell_coordinate(v, origin, res, inv):
    """(v - origin) / res, the grid coordinate of ``GridFrame.row_col``, by a multiplication
    (a division costs several times more) unless within 1e-7 of a cell edge, where the
    division itself decides: the two differ by an ulp or so, so the cells are the same."""
    c = (v - origin) * inv
    frac = c - np.floor(c)
    eps = 1e-7 * (1.0 + abs(c))
    if frac <= eps or frac >= 1.0 - eps:
        c = (v - origin) / res
    return c


@njit(cache=True)
def visible_obstacles(ranges, dirs, poses, params, grid, pts, zbuf, flat, zmin, row_min, counts,
                      hist, out):  # fmt: skip
    """Obstacle returns of range images (S, R W), written to ``out`` (M, 2); returns M.

    dirs (3, R W) unit beam directions; poses (S, 4): x, y, cos yaw, sin yaw of each scan's
    frame in the current one; params: (min_range, ground_radius, ground_percentile, mount
    height, max_height, obstacle_height, min_points, window); grid: (x0, y0, resolution, H, W).
    Workspaces: pts (N, 3), zbuf (N,), flat (N,) int64 for N >= S R W; zmin and
    row_min (H W,) float64 all inf and counts (H W,) int64 all 0 on entry, and so again on
    return; hist (B,) int64 (``percentile``).
    """
    min_range, radius, pct, mount, max_h, obst_h, min_points, window = params
    x0, y0, res, gh, gw = grid
    h, w = np.int64(gh), np.int64(gw)
    n = m = 0
    r_lo, r_hi, c_lo, c_hi = h, -1, w, -1
    inv = 1.0 / res
    for s in range(ranges.shape[0]):
        px, py, c, sn = poses[s, 0], poses[s, 1], poses[s, 2], poses[s, 3]
        for b in range(ranges.shape[1]):
            r = np.float64(ranges[s, b])
            if r <= min_range:
                continue
            bx = dirs[0, b] * r
            by = dirs[1, b] * r
            x = px + c * bx - sn * by
            y = py + sn * bx + c * by
            pts[n, 0], pts[n, 1], pts[n, 2] = x, y, dirs[2, b] * r
            if abs(x) < radius and abs(y) < radius:  # near: the global ground's sample
                d = np.sqrt(x * x + y * y)
                if abs(d - radius) <= _GUARD * radius:
                    d = np.hypot(x, y)
                if d < radius:
                    zbuf[m] = pts[n, 2]
                    m += 1
            rows = _cell_coordinate(x, x0, res, inv)
            cols = _cell_coordinate(y, y0, res, inv)
            if rows >= 0 and rows < h and cols >= 0 and cols < w:
                ri, ci = np.int64(np.floor(rows)), np.int64(np.floor(cols))
                flat[n] = ri * w + ci
                r_lo, r_hi = min(r_lo, ri), max(r_hi, ri)
                c_lo, c_hi = min(c_lo, ci), max(c_hi, ci)
            else:
                flat[n] = -1
            n += 1
    if n == 0:
        return 0
    if m == 0:
        for i in range(n):
            zbuf[i] = pts[i, 2]
        m = n
    g0 = percentile(zbuf, m, pct, hist)
    top = g0 + max_h
    for i in range(n):
        f = flat[i]
        z = pts[i, 2]
        if f >= 0 and z < top and z < zmin[f]:
            zmin[f] = z
    if r_hi < 0:
        return 0
    # Local ground: the minimum over window x window cells (inf beyond the grid), separably:
    # over columns into row_min, then over rows back into zmin (read no more); only the
    # cells in the box of those holding returns are needed.
    half = np.int64(window) // 2
    ra, rb = max(r_lo - half, 0), min(r_hi + half, h - 1)
    for i in range(ra, rb + 1):
        for j in range(c_lo, c_hi + 1):
            v = np.inf
            for jj in range(max(j - half, 0), min(j + half, w - 1) + 1):
                v = min(v, zmin[i * w + jj])
            row_min[i * w + j] = v
    for i in range(r_lo, r_hi + 1):
        for j in range(c_lo, c_hi + 1):
            v = np.inf
            for ii in range(max(i - half, 0), min(i + half, h - 1) + 1):
                v = min(v, row_min[ii * w + j])
            zmin[i * w + j] = v
    for i in range(n):
        f = flat[i]
        if f < 0:
            continue
        g = zmin[f]
        if not np.isfinite(g):
            g = g0
        dz = pts[i, 2] - g
        if dz > obst_h and dz < max_h:
            counts[f] += 1
        else:
            flat[i] = -1  # not tall: off the obstacle list
    m = 0
    for i in range(n):
        f = flat[i]
        if f >= 0 and counts[f] >= min_points:
            out[m, 0] = pts[i, 0]
            out[m, 1] = pts[i, 1]
            m += 1
    for i in range(ra, rb + 1):
        for j in range(max(c_lo - half, 0), min(c_hi + half, w - 1) + 1):
            zmin[i * w + j] = np.inf
            row_min[i * w + j] = np.inf
            counts[i * w + j] = 0
    return m


@njit(cache=True)
def bucket(points, n, grid, start, order):
    """Sort the points[:n] (n, 2) by grid cell (grid: x0, y0, cell side, H, W), dropping those
    off the grid: the points of cell f are points[order[start[f]:start[f + 1]]]. start
    (H W + 1,) int64 and order (n,) int64 are overwritten."""
    x0, y0, side, gh, gw = grid
    h, w = np.int64(gh), np.int64(gw)
    start[:] = 0
    for i in range(n):
        rows = (points[i, 0] - x0) / side
        cols = (points[i, 1] - y0) / side
        if rows >= 0 and rows < h and cols >= 0 and cols < w:
            start[np.int64(rows) * w + np.int64(cols) + 1] += 1
    for f in range(h * w):
        start[f + 1] += start[f]
    for i in range(n):  # start[f] walks from the first slot of cell f to the first of f + 1
        rows = (points[i, 0] - x0) / side
        cols = (points[i, 1] - y0) / side
        if rows >= 0 and rows < h and cols >= 0 and cols < w:
            f = np.int64(rows) * w + np.int64(cols)
            order[start[f]] = i
            start[f] += 1
    for f in range(h * w, 0, -1):
        start[f] = start[f - 1]
    start[0] = 0


@njit(cache=True)
def hits(samples, points, grid, start, order, radius, first_only, hit):
    """Which samples (K, M, 2) lie closer than ``radius`` to a bucketed point (``bucket``):
    fills hit (K, M) bool; with ``first_only`` a path's samples after its first hit are left
    False. A KD-tree query's test, sqrt(dx^2 + dy^2) < radius (and the squared distance below
    radius^2, its pruning bound)."""
    x0, y0, side, gh, gw = grid
    h, w = np.int64(gh), np.int64(gw)
    r2 = radius * radius
    for k in range(samples.shape[0]):
        for m in range(samples.shape[1]):
            hit[k, m] = False
        for m in range(samples.shape[1]):
            px, py = samples[k, m, 0], samples[k, m, 1]
            if not (np.isfinite(px) and np.isfinite(py)):
                continue
            # One cell more on each side than the disc's box needs: rounding at a cell edge.
            ra = max(np.int64(np.floor((px - radius - x0) / side)) - 1, 0)
            rb = min(np.int64(np.floor((px + radius - x0) / side)) + 1, h - 1)
            ca = max(np.int64(np.floor((py - radius - y0) / side)) - 1, 0)
            cb = min(np.int64(np.floor((py + radius - y0) / side)) + 1, w - 1)
            found = False
            for i in range(ra, rb + 1):
                for f in range(i * w + ca, i * w + cb + 1):
                    for q in range(start[f], start[f + 1]):
                        p = order[q]
                        dx = px - points[p, 0]
                        dy = py - points[p, 1]
                        d2 = dx * dx + dy * dy
                        if d2 < r2 and np.sqrt(d2) < radius:
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            hit[k, m] = found
            if found and first_only:
                break
