"""Untrusted files and numbers at the command line (issue 16): datasets whose indices or shard
paths lie, checkpoints with poisoned weights or giant sizes, hostile JSON and YAML, damaged ONNX
files and giant numbers each end in one line ``mtgnav: error: ...``, exit status 2, with nothing
written or overwritten."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from cli_output import error_line
from safetensors.torch import load_file, save_file

from mtgnav._io import sha256_file
from mtgnav.cli import main
from mtgnav.config import from_dict, to_dict
from mtgnav.models import MTGModel
from mtgnav.models import export as ex
from mtgnav.models.config import PRESETS, ModelConfig, tiny_sizes
from mtgnav.models.generator import shipped_checkpoint
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world import Cls, SemanticMap
from mtgnav.world.io import save_semantic_map


def fails(argv: list, capsys, *expected: str) -> str:
    """Run ``mtgnav argv``: exit status 2 and one error line holding every expected piece."""
    assert main([str(a) for a in argv]) == 2
    line = error_line(capsys)
    for piece in expected:
        assert piece in line, line
    return line


def billion_laughs() -> str:
    text = 'lol0: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    prev = "a"
    for i, name in enumerate("bcdefghi", start=1):
        text += f"lol{i}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
        prev = name
    return text


# ------------------------------------------------------------------------------ datasets


@pytest.fixture
def dataset(tmp_path, tiny_dataset):
    out = tmp_path / "ds"
    shutil.copytree(tiny_dataset, out)
    return out


def tamper_test_shard(root: Path, key: str, row: int, value: int) -> Path:
    """Set ``key[row, 0]`` of the first test shard to ``value`` and record the shard's new
    checksum in the manifest (as a forger would); returns the shard."""
    man_path = root / "manifest.json"
    man = json.loads(man_path.read_text())
    name = man["splits"]["test"][0]
    entry = next(w for w in man["worlds"] if w["name"] == name)
    shard = root / entry["file"]
    with h5py.File(shard, "a") as f:
        a = f[key][()]
        a[row, 0] = value
        del f[key]
        f.create_dataset(key, data=a)
    entry["sha256"] = sha256_file(shard)
    man_path.write_text(json.dumps(man))
    return shard


@pytest.mark.parametrize("key, value", [("samples/scans", 1_000_000), ("samples/odom", -5_000_000)])
def test_eval_on_a_shard_whose_sample_refers_outside_its_arrays(
    dataset, tmp_path, capsys, key, value
):
    shard = tamper_test_shard(dataset, key, 0, value)
    out = tmp_path / "eval"
    argv = ["eval", "--generator", "straight", "--data", dataset, "--out", out]
    fails(argv, capsys, str(shard), f"{key} refers to index {value}")
    assert not (out / "results.json").exists()


@pytest.mark.parametrize("kind", ["/dev/zero", "symlink", "../x", "absolute"])
def test_data_stats_refuses_shard_paths_outside_the_folder(dataset, capsys, kind):
    man_path = dataset / "manifest.json"
    man = json.loads(man_path.read_text())
    entry = man["worlds"][0]
    if kind == "symlink":
        shard = dataset / entry["file"]
        shard.unlink()
        os.symlink("/dev/zero", shard)
    elif kind == "absolute":
        entry["file"] = str((dataset / entry["file"]).resolve())
    else:
        entry["file"] = kind
    man_path.write_text(json.dumps(man))
    expected = "leads out of the dataset folder" if kind == "symlink" else "must be relative"
    fails(["data", "stats", dataset], capsys, expected)


# ------------------------------------------------------------------------------ checkpoints


@pytest.fixture
def shipped_copy(tmp_path):
    dst = tmp_path / "ck"
    shutil.copytree(shipped_checkpoint("mtg"), dst)
    return dst


def rewrite_weights(folder: Path, edit) -> None:
    """Edit the weights and record their new size and checksum in checkpoint.json."""
    weights = folder / "model.safetensors"
    tensors = load_file(weights)
    edit(tensors)
    save_file(tensors, weights)
    meta_path = folder / "checkpoint.json"
    meta = json.loads(meta_path.read_text())
    meta["files"]["model.safetensors"] = {
        "bytes": weights.stat().st_size,
        "sha256": sha256_file(weights),
    }
    meta_path.write_text(json.dumps(meta))


def poison(value: float):
    def edit(tensors):
        name = sorted(k for k in tensors if k.endswith("weight"))[0]
        tensors[name].view(-1)[0] = value

    return edit


def to_int32(tensors):
    for k in list(tensors):
        tensors[k] = tensors[k].to(torch.int32)


@pytest.mark.parametrize(
    "edit, expected",
    [
        (poison(float("nan")), "hold NaN or infinite weights"),
        (poison(float("inf")), "hold NaN or infinite weights"),
        (to_int32, "of the wrong type"),
    ],
)
def test_plan_and_export_refuse_poisoned_weights(
    shipped_copy, tmp_path, wall_pcd, capsys, edit, expected
):
    rewrite_weights(shipped_copy, edit)
    out = tmp_path / "plan"
    argv = ["plan", "--cloud", wall_pcd, "--generator", shipped_copy, "--goal=10,0", "--out", out]
    fails(argv, capsys, "model.safetensors", expected)
    assert not (out / "plan.json").exists()
    onnx_out = tmp_path / "m.onnx"
    fails(["export", "--generator", shipped_copy, "--out", onnx_out], capsys, expected)
    assert not onnx_out.exists()


@pytest.mark.parametrize(
    "raw, expected",
    [
        (lambda m: m["config"]["model"].update(latent_dim=10**12), "latent_dim"),
        (lambda m: json.dumps(m)[:-1] + ', "x": ' + "7" * 5000 + "}", "5,000 digits"),
        (lambda m: "[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
    ],
)
def test_hostile_checkpoint_json(shipped_copy, tmp_path, capsys, raw, expected):
    meta_path = shipped_copy / "checkpoint.json"
    meta = json.loads(meta_path.read_text())
    text = raw(meta)
    meta_path.write_text(json.dumps(meta) if text is None else text)
    onnx_out = tmp_path / "m.onnx"
    line = fails(["export", "--generator", shipped_copy, "--out", onnx_out], capsys, expected)
    assert str(meta_path) in line
    if expected == "latent_dim":
        assert "exceeds the bound 8,192" in line
    assert not onnx_out.exists()


# ------------------------------------------------------------------------------ maps and bags


def test_a_map_yaml_alias_bomb_is_refused(tmp_path, capsys):
    classes = np.full((40, 40), Cls.SIDEWALK, np.uint8)
    yaml_path = tmp_path / "map.yaml"
    save_semantic_map(SemanticMap(classes, 0.5, (0.0, 0.0), "m"), yaml_path)
    yaml_path.write_text(billion_laughs() + yaml_path.read_text())
    fails(
        ["world", "show", yaml_path, "--out", tmp_path / "x.png"], capsys, str(yaml_path), "alias"
    )
    assert not (tmp_path / "x.png").exists()


def test_a_bag_metadata_alias_bomb_is_refused_before_rosbags_reads_it(tmp_path, capsys):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(billion_laughs() + "rosbag2_bagfile_information: *i\n")
    fails(["bag", "info", bag], capsys, str(bag / "metadata.yaml"), "alias")


# ------------------------------------------------------------------------------ ONNX files


@pytest.fixture(scope="module")
def tiny_onnx(tmp_path_factory):
    cfg = from_dict(ModelConfig, {**to_dict(PRESETS["mtg"][0]), **tiny_sizes()})
    torch.manual_seed(0)
    model = MTGModel(cfg, SensorSpec(azimuth_resolution_deg=4.0), TaskSpec()).eval()
    path = tmp_path_factory.mktemp("onnx") / "tiny.onnx"
    ex.export_onnx(model, path, name="tiny")
    return path


def test_plan_refuses_a_damaged_onnx_copy(tiny_onnx, tmp_path, wall_pcd, capsys):
    import onnx

    data = bytearray(tiny_onnx.read_bytes())
    weights = max(onnx.load(tiny_onnx).graph.initializer, key=lambda t: len(t.raw_data)).raw_data
    start = data.find(weights) + len(weights) // 2
    data[start : start + 64] = bytes(b ^ 0xFF for b in data[start : start + 64])
    damaged = tmp_path / "damaged.onnx"
    damaged.write_bytes(bytes(data))
    out = tmp_path / "plan"
    argv = ["plan", "--cloud", wall_pcd, "--generator", damaged, "--goal=10,0", "--out", out]
    fails(argv, capsys, str(damaged), "checksum differs")
    assert not (out / "plan.json").exists()


def test_export_keeps_an_existing_file_without_overwrite(tmp_path, capsys):
    out = tmp_path / "existing.onnx"
    out.write_bytes(b"keep me")
    fails(["export", "--generator", "mtg", "--out", out], capsys, "exists; pass --overwrite")
    assert out.read_bytes() == b"keep me"


# ------------------------------------------------------------------------------ giant numbers


@pytest.mark.parametrize(
    "argv, expected",
    [
        (
            ["data", "synth", "--worlds", 3, "--set", "sensor.azimuth_resolution_deg=1e-9"],
            "3.6e+11 columns over hfov_deg 360, more than the bound 36,000",
        ),
        (
            ["data", "synth", "--worlds", 3, "--frames-per-world", 10**12],
            "frames_per_world must lie in 1..100,000",
        ),
        (["data", "synth", "--worlds", 10**9], "--worlds 1,000,000,000 exceeds the bound 100,000"),
        (
            ["data", "synth", "--worlds", 3, "--set", "task.k=1000000000"],
            "TaskSpec.k 1,000,000,000 exceeds the bound 256",
        ),
        (["data", "synth", "--worlds", 3, "--workers", 10**6], "--workers 1,000,000"),
    ],
)
def test_giant_numbers_for_a_build_are_refused_before_anything_is_written(
    tmp_path, capsys, argv, expected
):
    out = tmp_path / "ds"
    fails([*argv, "--out", out], capsys, expected)
    assert not out.exists()


def test_world_generate_refuses_a_giant_size(tmp_path, capsys):
    out = tmp_path / "w.yaml"
    fails(["world", "generate", "--size", "1e9", "--out", out], capsys, "exceeds the bound 5000 m")
    assert not out.exists()


def test_eval_refuses_a_million_threads(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval", "--generator", "straight", "--data", tiny_dataset, "--out", out]
    fails([*argv, "--threads", 10**6], capsys, "--threads 1,000,000 exceeds the bound 1024")
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--worlds", 10**9], "--worlds 1,000,000,000 exceeds the bound 10,000"),
        (["--worlds", 1, "--workers", 10**6], "--workers 1,000,000 exceeds the bound 256"),
        (["--worlds", 1, "--pairs", 10**9], "pairs 1,000,000,000 exceeds the bound 100,000"),
    ],
)
def test_navigate_benchmark_refuses_giant_counts(tmp_path, capsys, extra, expected):
    out = tmp_path / "bench"
    argv = ["navigate", "benchmark", *extra, "--planner", "beeline", "--out", out]
    fails(argv, capsys, expected)
    assert not out.exists()
