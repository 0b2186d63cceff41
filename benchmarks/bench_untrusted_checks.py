"""What the untrusted-input checks (docs/untrusted-input.md) cost on honest files.

Times, median of ``--repeat`` runs, on the shipped ``mtg`` checkpoint and its ONNX export (made
once through the cache) and on a shard of a dataset folder if one is given:

- ``checkpoint.json``: ``safe_load.load_json`` against plain ``json.loads``;
- the safetensors header check and the finiteness test of the weights;
- the model on the meta device (shapes for the header check);
- the ONNX weights checksum;
- ``check_shard`` (every index of a shard) against ``read_shard`` as a whole.

Usage: ``python benchmarks/bench_untrusted_checks.py [--data DATASET] [--repeat 20]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import torch


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main() -> None:
    import onnx

    import mtgnav.models.checkpoint as mc
    from mtgnav import safe_load
    from mtgnav.models.generator import shipped_checkpoint
    from mtgnav.planning.onnx_backend import pretrained_onnx

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", help="dataset folder whose first shard is timed")
    p.add_argument("--repeat", type=int, default=20)
    args = p.parse_args()
    torch.set_num_threads(1)

    folder = shipped_checkpoint("mtg")
    meta_path = folder / mc.META
    weights = folder / mc.WEIGHTS
    meta = mc.read_model_meta(folder)
    model = mc._model_on_meta(meta)
    expected = mc.expected_tensors(model)
    tensors = mc.read_tensors(weights)
    graph = onnx.load(pretrained_onnx("mtg")).graph
    rows = [
        ("checkpoint.json, json.loads", lambda: json.loads(meta_path.read_text())),
        ("checkpoint.json, safe_load.load_json", lambda: safe_load.load_json(meta_path)),
        ("model on the meta device", lambda: mc._model_on_meta(meta)),
        ("safetensors header check", lambda: mc.check_header(weights, expected)),
        ("reading the weights", lambda: mc.read_tensors(weights)),
        ("finiteness of the weights", lambda: mc.require_finite(tensors, weights)),
        ("ONNX weights checksum", lambda: safe_load.onnx_weights_sha256(graph)),
    ]
    if args.data:
        from pathlib import Path

        from mtgnav.data.format import check_shard, read_manifest, read_shard

        root = Path(args.data)
        path = root / read_manifest(root)["worlds"][0]["file"]
        shard = read_shard(path)
        rows += [
            (f"read_shard {path.name}", lambda: read_shard(path)),
            ("check_shard (every index)", lambda: check_shard(shard, path)),
        ]
    n = sum(t.numel() for t in tensors.values())
    print(f"shipped mtg: {n:,} parameters; median of {args.repeat} runs, 1 torch thread\n")
    print("| step | ms |\n|---|---|")
    for label, fn in rows:
        print(f"| {label} | {median_ms(fn, args.repeat):.2f} |")


if __name__ == "__main__":
    main()
