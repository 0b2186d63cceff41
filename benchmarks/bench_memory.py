"""Peak memory of a process that only plans (ONNX backend), and what it is made of.

Each line is a fresh process that goes one step further than the one before and reports its
RSS high-water (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) and which of numba, torch and
scipy it has loaded: NumPy alone; ``import mtgnav.planning``; the shipped ``mtg`` exported to
ONNX and opened by ``Planner``; one streamed cycle (the compiled kernels load: numba starts);
30 streamed cycles of the simulated street (``bench_planner_cycle.Stream``, arrays as a robot's
driver gives them). Two more lines split numba's share: a process that only imports numba, and
one that also runs a cached kernel. The goal (issue 18) is a planner-only peak <= 200 MB.

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_memory.py [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent

PRELUDE = textwrap.dedent(
    """
    import json, os, resource, sys
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.path.insert(0, {here!r})
    import numpy as np
    """
)
REPORT = textwrap.dedent(
    """
    print(json.dumps({"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      **{m: m in sys.modules for m in ("numba", "torch", "scipy")}}))
    """
)
PLANNER = textwrap.dedent(
    """
    import mtgnav.planning
    from mtgnav.planning import Planner
    planner = Planner.from_pretrained("mtg", backend="onnx")
    """
)
STREAM = textwrap.dedent(
    """
    from bench_planner_cycle import Stream, street_clouds
    stream = Stream(planner, street_clouds(planner.sensor))
    for _ in range({cycles}):
        plan = stream.cycle()
    assert plan.status == "ok", plan.status
    """
)
KERNEL = textwrap.dedent(
    """
    from mtgnav.sensors import _binning
    _binning.percentile(np.arange(10.0), 10, 50.0, np.zeros(16, np.int64))
    """
)

STEPS = {
    "numpy": "",
    "import mtgnav.planning": "import mtgnav.planning\n",
    "+ ONNX planner opened": PLANNER,
    "+ 1 streamed cycle": PLANNER + STREAM.format(cycles=1),
    "+ 30 streamed cycles (peak)": PLANNER + STREAM.format(cycles=30),
    "numba imported only": "import numba\n",
    "numba + one cached kernel run": KERNEL,
}


def measure(body: str) -> dict:
    """Peak RSS [MB] and loaded packages of a fresh process running ``body``."""
    code = PRELUDE.format(here=str(HERE)) + body + REPORT
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=os.environ
    )
    if done.returncode:
        raise SystemExit(f"the child process failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args()
    rows = {}
    print(f"{'process':<32}{'peak RSS [MB]':>14}  loaded")
    for name, body in STEPS.items():
        r = rows[name] = measure(body)
        loaded = ", ".join(m for m in ("numba", "torch", "scipy") if r[m]) or "-"
        print(f"{name:<32}{r['peak_mb']:>14.0f}  {loaded}")
    if args.json:
        from mtgnav._io import atomic_write_json

        atomic_write_json(args.json, rows)


if __name__ == "__main__":
    main()
