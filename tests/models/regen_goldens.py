"""Regenerate ``tests/models/data/golden_<variant>.npz`` after the shipped weights change:

    python -m tests.models.regen_goldens            # from the repository root
    python -m tests.models.regen_goldens --frames   # also rebuild the three input frames

Three fixed frames (``frames()``: the real XT16 room scan, a simulated street, a simulated
campus sidewalk) are stored in ``golden_frames.npz`` (ranges as uint16 centimetres); each
shipped variant's torch trajectories and confidences on them, with its fixed noise, go to
``golden_<variant>.npz`` together with the weights' signature. Only ``.npz`` of plain arrays.
"""

import os
import sys
from pathlib import Path

import numpy as np

from mtgnav._io import atomic_path
from mtgnav.sensors.scan import Observation
from mtgnav.spec import SensorSpec

DATA = Path(__file__).parent / "data"
FRAMES = DATA / "golden_frames.npz"
FRAME_NAMES = ("xt16", "street", "campus")


def golden_path(variant: str) -> Path:
    return DATA / f"golden_{variant}.npz"


def frames() -> dict[str, dict[str, np.ndarray]]:
    """The three frames' observations: ranges_cm (S, R, W) uint16 [cm] (0: no return),
    intensity (S, R, W) uint8, velocities (V, 2) float32, binned with the default
    ``SensorSpec``."""
    from tests.planning.cycle_scenes import SENSOR, XT16, _turned, campus_scans, street_boxes

    from mtgnav.planning import Planner
    from mtgnav.sensors.pointcloud import as_points
    from mtgnav.sensors.synthetic import box_observation

    def streamed(clouds: list, v: float, w: float):
        planner = Planner("geometric")
        period = SENSOR.scan_period
        for t in np.arange(-1.5, (len(clouds) - 1) * period + 1e-9, SENSOR.velocity_period):
            planner.add_odometry(v, w, float(t))
        for i, cloud in enumerate(clouds):
            planner.add_scan(cloud, i * period)
        return planner.observation()

    xyz = as_points(XT16).xyz
    xyz = xyz[~np.isnan(xyz).any(axis=1)]
    turn = 0.3 * np.arange(SENSOR.n_scans) * SENSOR.scan_period
    obs = {
        "xt16": streamed([_turned(xyz, a) for a in turn], 0.0, 0.3),
        "street": box_observation(street_boxes(), v=1.0, w=0.05, sensor=SENSOR),
        "campus": streamed([s.points() for s in campus_scans(SENSOR.n_scans)], 1.0, 0.25),
    }
    return {
        name: {
            "ranges_cm": np.round(np.asarray(o.ranges) * 100.0).astype(np.uint16),
            "intensity": np.asarray(o.intensity, np.uint8),
            "velocities": np.asarray(o.velocities, np.float32),
        }
        for name, o in obs.items()
    }


def load_frames() -> dict[str, Observation]:
    """The stored frames as observations (ranges back in metres)."""
    stored = np.load(FRAMES, allow_pickle=False)
    geometry = SensorSpec().geometry()
    return {
        name: Observation(
            ranges=stored[f"{name}/ranges_cm"].astype(np.float32) / np.float32(100.0),
            intensity=stored[f"{name}/intensity"],
            velocities=stored[f"{name}/velocities"],
            geometry=geometry,
        )
        for name in FRAME_NAMES
    }


def torch_outputs(variant: str, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The shipped ``variant``'s trajectories (K, T, 2) [m] and confidences (K,) on ``obs``
    with its fixed noise (what the planner's torch backend gives)."""
    from mtgnav.models.generator import load_learned, shipped_checkpoint

    out = load_learned(shipped_checkpoint(variant), name=variant).generate(obs)
    return np.asarray(out.trajectories, np.float32), np.asarray(out.confidence, np.float32)


def save(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to the ``.npz`` file ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    from mtgnav.models.checkpoint import read_model_meta
    from mtgnav.models.generator import SHIPPED_NAMES, shipped_checkpoint

    torch.set_num_threads(1)
    if "--frames" in sys.argv[1:] or not FRAMES.exists():
        made = frames()
        save(FRAMES, {f"{n}/{k}": v for n, arrays in made.items() for k, v in arrays.items()})
    observations = load_frames()
    for variant in SHIPPED_NAMES:
        signature = read_model_meta(shipped_checkpoint(variant)).model_signature
        arrays = {"model_signature": np.array(signature)}
        for name in FRAME_NAMES:
            arrays[f"{name}/trajectories"], arrays[f"{name}/confidence"] = torch_outputs(
                variant, observations[name]
            )
        save(golden_path(variant), arrays)
        print(f"{golden_path(variant)}: {sorted(arrays)}", file=sys.stderr)


if __name__ == "__main__":
    main()
