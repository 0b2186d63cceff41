"""Checkpoints as untrusted input: the config's sizes are checked against stated bounds and the
safetensors header (names, shapes, dtypes) against the model the config builds, before any
tensor is allocated or read; NaN, inf and integer weights are refused, naming the tensors."""

import json

import pytest
import torch
from safetensors.torch import load_file, save_file
from synthetic_training import GRID, SENSOR, TASK

import mtgnav.models.checkpoint as mc
from mtgnav._io import sha256_file
from mtgnav.training.checkpoint import (
    CheckpointError,
    DatasetInfo,
    load_checkpoint,
    save_checkpoint,
)

INFO = DatasetInfo("synthetic0000000", TASK, SENSOR, GRID)


@pytest.fixture
def saved(tmp_path, tiny_model):
    model, cfg = tiny_model()
    return save_checkpoint(tmp_path / "ck", model, cfg, INFO, step=1, epoch=0)


def edit_meta(path, edit):
    meta_path = path / "checkpoint.json"
    meta = json.loads(meta_path.read_text())
    edit(meta)
    meta_path.write_text(json.dumps(meta))


def rewrite_weights(path, edit):
    """Apply ``edit`` to the weights dict, save it and record its new size and checksum (as
    someone altering a checkpoint would)."""
    weights = path / "model.safetensors"
    tensors = load_file(weights)
    edit(tensors)
    save_file(tensors, weights)
    rec = {"bytes": weights.stat().st_size, "sha256": sha256_file(weights)}
    edit_meta(path, lambda m: m["files"].update({"model.safetensors": rec}))


@pytest.fixture
def no_tensor_reads(monkeypatch):
    """Fail the test if any safetensors file is read in full."""

    def refuse(path):
        raise AssertionError(f"read {path} before checking its header")

    monkeypatch.setattr(mc, "read_tensors", refuse)


@pytest.mark.parametrize(
    "field, value, bound",
    [
        ("latent_dim", 10**12, "8,192"),
        ("gru_hidden", 10**9, "8,192"),
        ("range_columns", 10**8, "36,000"),
    ],
)
def test_sizes_beyond_their_bound_are_refused_naming_field_and_bound(
    saved, no_tensor_reads, field, value, bound
):
    edit_meta(saved, lambda m: m["config"]["model"].update({field: value}))
    with pytest.raises(CheckpointError, match=f"{field} {value:,} exceeds the bound {bound}"):
        load_checkpoint(saved)


def test_a_model_above_the_parameter_bound_is_refused_before_it_is_built(
    saved, monkeypatch, no_tensor_reads
):
    monkeypatch.setattr(mc, "MAX_PARAMETERS", 1000)
    with pytest.raises(CheckpointError, match=r"parameters, more than the bound 1,000"):
        load_checkpoint(saved)


def test_task_and_sensor_sizes_in_the_dataset_entry_are_bounded(saved, no_tensor_reads):
    edit_meta(saved, lambda m: m["dataset"]["task"].update(k=10**9))
    with pytest.raises(CheckpointError, match="TaskSpec.k 1,000,000,000 exceeds the bound 256"):
        load_checkpoint(saved)


@pytest.mark.parametrize(
    "raw, message",
    [
        ('{"format": ' + "1" * 5000 + "}", "an integer of 5,000 digits"),
        ("[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
    ],
)
def test_hostile_checkpoint_json_is_refused_naming_the_file(saved, raw, message):
    (saved / "checkpoint.json").write_text(raw)
    with pytest.raises(CheckpointError, match=message) as e:
        load_checkpoint(saved)
    assert str(saved / "checkpoint.json") in str(e.value)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.pop(sorted(t)[0]), "missing from the checkpoint"),
        (lambda t: t.update(extra=torch.zeros(2)), "not in the model: extra"),
        (lambda t: t.update({sorted(t)[0]: torch.zeros(3, 1)}), "of another shape"),
        (
            lambda t: t.update({k: v.to(torch.int32) for k, v in t.items() if "weight" in k}),
            r"tensor\(s\) of the wrong type \(weights are floating point\): .* I32",
        ),
    ],
)
def test_the_header_is_checked_against_the_model_before_any_tensor_is_read(
    saved, no_tensor_reads, edit, message
):
    rewrite_weights(saved, edit)
    with pytest.raises(CheckpointError, match=message) as e:
        load_checkpoint(saved)
    assert "model.safetensors" in str(e.value)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_weights_are_refused_naming_the_tensor(saved, value):
    name = "attention.linear1.bias"

    def poison(t):
        assert name in t
        t[name][0] = value

    rewrite_weights(saved, poison)
    with pytest.raises(
        CheckpointError, match=f"hold NaN or infinite weights: {name} \\(1 values\\)"
    ):
        load_checkpoint(saved)


def test_a_header_length_beyond_the_file_is_refused(saved):
    weights = saved / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[:8] = (2**40).to_bytes(8, "little")
    weights.write_bytes(bytes(data))
    rec = {"bytes": weights.stat().st_size, "sha256": sha256_file(weights)}
    edit_meta(saved, lambda m: m["files"].update({"model.safetensors": rec}))
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(saved)


def test_half_precision_weights_still_load(saved):
    rewrite_weights(saved, lambda t: t.update({k: v.half() for k, v in t.items()}))
    model, _, _ = load_checkpoint(saved)
    assert all(p.dtype == torch.float32 for p in model.parameters())
