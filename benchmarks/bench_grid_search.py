"""The project's grid search (``groundtruth.planner.dijkstra``, numba) beside the libraries that
could replace it: ``scipy.sparse.csgraph.dijkstra`` on the same 8-connected graph (built per
costmap, as a replacement would have to) and ``skimage.graph.MCP_Geometric`` (the same move
costs, but it cuts past blocked corners, so its costs differ). Single core, best of ``--repeat``.

Workloads: a ground-truth search (a 50 m x 50 m crop of a campus costmap at 0.2 m with the
ground truth's cost cutoff) and a whole-map search (200 m x 200 m, no cutoff, the navigation
benchmark's shortest-path length).
Run: .venv/bin/python benchmarks/bench_grid_search.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.sparse import coo_matrix  # noqa: E402
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra  # noqa: E402
from skimage.graph import MCP_Geometric  # noqa: E402

from mtgnav.groundtruth import GroundTruthConfig, build_costmap, dijkstra  # noqa: E402
from mtgnav.groundtruth.planner import DC, DR  # noqa: E402
from mtgnav.spec import TaskSpec  # noqa: E402
from mtgnav.world.campus import CampusConfig, generate_campus  # noqa: E402


def grid_graph(cost: np.ndarray, cell: float) -> coo_matrix:
    """The search's graph (move length x mean multiplier, no corner cutting) as a matrix."""
    h, w = cost.shape
    free = np.isfinite(cost)
    r, c = np.indices((h, w))
    rows, cols, weights = [], [], []
    for dr, dc in zip(DR, DC, strict=True):
        rr, cc = np.clip(r + dr, 0, h - 1), np.clip(c + dc, 0, w - 1)
        ok = (r + dr == rr) & (c + dc == cc) & free & free[rr, cc]
        if dr and dc:
            ok &= free[r, cc] & free[rr, c]
        step = cell * (np.sqrt(2.0) if dr and dc else 1.0)
        rows.append((r * w + c)[ok])
        cols.append((rr * w + cc)[ok])
        weights.append(step * 0.5 * (cost[r, c][ok].astype(np.float64) + cost[rr, cc][ok]))
    n = h * w
    return coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), (n, n)
    )


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    m = generate_campus(CampusConfig(size_m=(200.0, 200.0)), seed=0)
    gt = GroundTruthConfig()
    task = TaskSpec()
    cm = build_costmap(m, task.profile, task.robot_radius, gt.planning_resolution,
                       gt.clearance_scale, gt.clearance_weight)  # fmt: skip
    res = cm.resolution
    free = np.argwhere(cm.free)
    centre = free[np.argmin(np.hypot(*(free - np.array(cm.cost.shape) / 2).T))]
    half = int(25.0 / res)
    crop = cm.cost[centre[0] - half : centre[0] + half, centre[1] - half : centre[1] + half]
    max_cost = gt.max_detour * task.horizon * (1.0 + gt.clearance_weight)
    cases = {
        "ground truth (50 m crop, cutoff)": (crop, (half, half), max_cost),
        "whole map (200 m, no cutoff)": (cm.cost, tuple(centre), np.inf),
    }
    dijkstra(crop, (half, half), res)  # compile
    print(f"{'workload':36s} {'cells':>9s} {'numba':>8s} {'scipy':>8s} {'(graph)':>8s} "
          f"{'skimage':>8s}  [ms]  max |scipy - numba| / cost")  # fmt: skip
    for name, (cost, start, limit) in cases.items():
        index = start[0] * cost.shape[1] + start[1]
        t_numba = best(lambda c=cost, s=start, lim=limit: dijkstra(c, s, res, lim), args.repeat)
        t_graph = best(lambda c=cost: grid_graph(c, res).tocsr(), args.repeat)
        graph = grid_graph(cost, res).tocsr()

        def scipy_search(g=graph, i=index, lim=limit):
            return csgraph_dijkstra(g, indices=i, limit=lim, return_predecessors=True)

        t_scipy = best(scipy_search, args.repeat)
        mcp_cost = np.where(np.isfinite(cost), cost, -1.0)  # negative: impassable for MCP
        t_mcp = best(lambda c=mcp_cost, s=start: MCP_Geometric(c).find_costs([s]), args.repeat)
        ours = dijkstra(cost, start, res, limit).cost
        ref = scipy_search()[0].reshape(cost.shape)
        both = np.isfinite(ours) & np.isfinite(ref)
        assert (np.isfinite(ours) == np.isfinite(ref)).all()
        err = float(np.max(np.abs(ours[both] - ref[both]) / np.maximum(ref[both], 1e-9)))
        print(f"{name:36s} {cost.size:9d} {t_numba:8.2f} {t_scipy + t_graph:8.2f} "
              f"{t_graph:8.2f} {t_mcp:8.2f}        {err:.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
