"""Ground-truth trajectories (the paper's grid-search paths) and the grid search behind them."""

from mtgnav.groundtruth.paths import (
    GroundTruth,
    GroundTruthConfig,
    GroundTruthPlanner,
    reduce_paths,
    resample_polyline,
    view_mask,
)
from mtgnav.groundtruth.planner import (
    Costmap,
    SearchResult,
    build_costmap,
    dijkstra,
    nearest_free,
    string_pull,
    trace_path,
)

__all__ = [
    "Costmap",
    "GroundTruth",
    "GroundTruthConfig",
    "GroundTruthPlanner",
    "SearchResult",
    "build_costmap",
    "dijkstra",
    "nearest_free",
    "reduce_paths",
    "resample_polyline",
    "string_pull",
    "trace_path",
    "view_mask",
]
