"""The planner cycle split into its stages, beside a fixed reference workload in the same process.

A cycle: with "1 new cloud", the streaming step a robot runs at the lidar's rate (``add_scan`` of
one new cloud, binned on arrival, then ``plan`` on the history of 3 scans); with "3 clouds",
``plan_clouds`` on 3 clouds (all 3 binned). Scenes: the real Hesai XT16 room scan
(``tests/data/real_scans``, turned a little per step) and a simulated street (``bench_onnx``:
ground, facades, trees; N x 4 clouds). Backends: the shipped ``mtg`` with torch and with ONNX
Runtime, 1 thread. Stages (``Plan.cpu_ms``): binning, history (the observation assembled and
checked), model, safety (visible obstacles and the path check), choice.

All figures are process CPU time (``time.process_time``), medians over the calls. The reference
workload (a fixed numpy sort and matmul loop, ``reference()``) runs between the cycles, so a load
from other processes slows both alike: "x ref" is a cycle's share of the reference, comparable
across machines. Peak RSS: a fresh process that imports only the planning path, opens the ONNX
planner and streams 30 cycles of the street (arrays, as a robot's driver gives them; no PCD
reader) reports ``VmHWM`` (goal <= 200 MB).

Run: ``nice -n 0 .venv/bin/python benchmarks/bench_planner_cycle.py [--calls 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from mtgnav.planning import Planner  # noqa: E402
from mtgnav.sensors.pointcloud import as_points  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_onnx import GOAL, VELOCITY, street_clouds  # noqa: E402

XT16 = Path(__file__).parents[1] / "tests/data/real_scans/hesai_xt16_1732848128093928016.pcd"
STAGES = ("binning", "history", "model", "safety", "choice")
_REF: dict[str, np.ndarray] = {}  # the reference's inputs, made on first use


def reference() -> None:
    """The fixed reference workload: sort 1,500,000 floats and multiply 192 x 192 matrices 36
    times (about 35 ms of one core of this 2-core development machine: the 5 ms goal of a
    cycle is 0.15 of it)."""
    if not _REF:
        _REF["sort"] = np.random.default_rng(0).random(1_500_000)
        _REF["mat"] = np.random.default_rng(1).random((192, 192))
    np.sort(_REF["sort"])
    m = _REF["mat"]
    for _ in range(36):
        m = (_REF["mat"] @ m) / 192.0


def xt16_clouds(n: int = 8) -> list[np.ndarray]:
    """The real room scan (N, 3) float32, turned by 2 degrees per cloud (a turn keeps every
    point's elevation: real 16-ring clouds)."""
    xyz = as_points(XT16).xyz
    xyz = xyz[~np.isnan(xyz).any(axis=1)]
    out = []
    for a in np.deg2rad(2.0) * np.arange(n):
        c, s = np.cos(a), np.sin(a)
        x, y = xyz[:, 0], xyz[:, 1]
        out.append(np.stack([c * x + s * y, -s * x + c * y, xyz[:, 2]], -1).astype(np.float32))
    return out


class Stream:
    """A planner fed one new cloud per cycle (cycling through ``clouds``), with odometry."""

    def __init__(self, planner: Planner, clouds: list) -> None:
        self.planner, self.clouds, self.t, self.i = planner, clouds, 0.0, 0
        for _ in range(20):
            self.t += planner.sensor.velocity_period
            planner.add_odometry(*VELOCITY, self.t)
        for _ in range(planner.sensor.n_scans):
            self.cycle()

    def cycle(self):
        p, period = self.planner, self.planner.sensor.scan_period
        self.t += period
        p.add_odometry(*VELOCITY, self.t - period / 2)
        p.add_odometry(*VELOCITY, self.t)
        p.add_scan(self.clouds[self.i % len(self.clouds)], self.t)
        self.i += 1
        if self.i >= p.sensor.n_scans:
            return p.plan(goal=GOAL)
        return None


def measure(configs: dict, calls: int) -> dict:
    """Per config: median CPU ms of the cycle and of each stage, and of the reference."""
    rows: dict[str, list[dict]] = {name: [] for name in configs}
    ref: list[float] = []
    for _ in range(calls):
        c = time.process_time()
        reference()
        ref.append(1e3 * (time.process_time() - c))
        for name, run in configs.items():
            c = time.process_time()
            plan = run()
            total = 1e3 * (time.process_time() - c)
            rows[name].append(dict(plan.cpu_ms, cycle=total))
    out = {"reference": float(np.median(ref))}
    for name, r in rows.items():
        out[name] = {k: float(np.median([x[k] for x in r])) for k in (*STAGES, "cycle")}
    return out


RSS_CHILD = textwrap.dedent(
    """
    import json, os, sys
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.path.insert(0, os.path.dirname(sys.argv[1]))
    from bench_planner_cycle import Stream, street_clouds
    from mtgnav.planning import Planner
    planner = Planner.from_pretrained("mtg", backend="onnx")
    stream = Stream(planner, street_clouds(planner.sensor))
    for _ in range(30):
        plan = stream.cycle()
    with open("/proc/self/status") as f:
        hwm = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    print(json.dumps({"rss_mb": hwm / 1024, "torch_imported": "torch" in sys.modules,
                      "status": plan.status}))
    """
)


def peak_rss() -> dict:
    done = subprocess.run(
        [sys.executable, "-c", RSS_CHILD, os.path.abspath(__file__)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200, help="timed cycles per config")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    planners = {b: Planner.from_pretrained("mtg", backend=b) for b in ("onnx", "torch")}
    scenes = {"xt16": xt16_clouds(), "street": street_clouds(planners["onnx"].sensor)}
    configs = {}
    for backend in ("onnx", "torch"):
        for scene, clouds in scenes.items():
            stream = Stream(Planner.from_pretrained("mtg", backend=backend), clouds)
            configs[f"{scene} 1 new cloud {backend}"] = stream.cycle
            batch = clouds[:3]
            p = planners[backend]
            configs[f"{scene} 3 clouds {backend}"] = lambda p=p, b=batch: p.plan_clouds(
                b, VELOCITY, GOAL
            )
    for run in configs.values():  # warm up: compile, caches
        for _ in range(5):
            run()
    sizes = {s: len(c[0]) for s, c in scenes.items()}
    print(f"clouds: xt16 {sizes['xt16']} points (x, y, z), street {sizes['street']} (+ intensity)")
    load = os.getloadavg()
    res = measure(configs, args.calls)
    ref = res.pop("reference")
    print(f"reference workload {ref:.2f} ms CPU (median); load average {load[0]:.2f} at start")
    head = "".join(f"{s:>9}" for s in STAGES)
    print(f"{'cycle [CPU ms, median]':<30}{head}{'cycle':>9}{'x ref':>8}")
    for name, r in res.items():
        stages = "".join(f"{r[s]:>9.2f}" for s in STAGES)
        print(f"{name:<30}{stages}{r['cycle']:>9.2f}{r['cycle'] / ref:>8.3f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    r = peak_rss()
    print(
        f"peak RSS, a process that only plans (ONNX, 30 cycles): {r['rss_mb']:.0f} MB "
        f"(torch imported: {r['torch_imported']})"
    )


if __name__ == "__main__":
    main()
