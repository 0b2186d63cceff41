"""ONNX files as untrusted input: the export's metadata carries a checksum of its weights, which
the reader verifies before ONNX Runtime sees the file (64 flipped bytes are refused), and every
metadata value is checked (intensity divisor, counts and shapes against the specs, the name)."""

import json

import onnx
import pytest
import torch

from mtgnav.config import from_dict, to_dict
from mtgnav.models import MTGModel
from mtgnav.models import export as ex
from mtgnav.models.config import PRESETS, ModelConfig, tiny_sizes
from mtgnav.planning import onnx_backend as ob
from mtgnav.spec import SensorSpec, TaskSpec

SENSOR = SensorSpec(azimuth_resolution_deg=4.0)  # 16 x 90 range images


def tiny_model() -> MTGModel:
    cfg = from_dict(ModelConfig, {**to_dict(PRESETS["mtg"][0]), **tiny_sizes()})
    torch.manual_seed(0)
    return MTGModel(cfg, SENSOR, TaskSpec(k=3, n_waypoints=8)).eval()


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    path = tmp_path_factory.mktemp("onnx") / "tiny.onnx"
    ex.export_onnx(tiny_model(), path, name="tiny")
    return path


def test_an_intact_export_loads_and_records_its_checksum(exported):
    gen = ob.load_onnx_generator(exported)
    meta = gen.info.raw
    assert meta["version"] == ex.FORMAT_VERSION == 2
    assert meta["weights_sha256"] == ex.safe_load.onnx_weights_sha256(onnx.load(exported).graph)


def test_64_flipped_bytes_in_the_weights_are_refused(exported, tmp_path):
    data = bytearray(exported.read_bytes())
    proto = onnx.load(exported)
    biggest = max(proto.graph.initializer, key=lambda t: len(t.raw_data))
    start = data.find(biggest.raw_data) + len(biggest.raw_data) // 2
    assert len(biggest.raw_data) > 64 and start > 0
    for i in range(start, start + 64):
        data[i] ^= 0xFF
    damaged = tmp_path / "damaged.onnx"
    damaged.write_bytes(bytes(data))
    with pytest.raises(ob.OnnxBackendError, match="weights' checksum differs") as e:
        ob.load_onnx_generator(damaged)
    assert str(damaged) in str(e.value)


def with_metadata(src, dst, edit):
    """Copy ONNX file ``src`` to ``dst`` with its "mtgnav" metadata edited (weights intact)."""
    proto = onnx.load(src)
    (entry,) = [p for p in proto.metadata_props if p.key == ob.METADATA_KEY]
    meta = json.loads(entry.value)
    edit(meta)
    entry.value = json.dumps(meta) if isinstance(meta, dict) else meta
    onnx.save(proto, dst)
    return dst


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda m: m.update(intensity_divisor=0), "intensity_divisor must be finite and > 0"),
        (lambda m: m.update(intensity_divisor=float("nan")), "intensity_divisor must be finite"),
        (lambda m: m.update(n_scans=5), "metadata n_scans is 5, but its sensor and task specs"),
        (lambda m: m.update(k=4), "metadata k is 4"),
        (lambda m: m["inputs"].update(ranges=["B", 3, 16, 91]), "metadata inputs.ranges"),
        (lambda m: m.update(name="a\nb"), "name must be 1 to 200 printable characters"),
        (lambda m: m["fixed_noise"].__setitem__(0, float("inf")), "fixed_noise holds NaN"),
        (lambda m: m["inputs"].update(noise=["B", 10**9]), "noise shape"),
        (lambda m: m.update(version=1), "export format version 1 is not one this mtgnav reads"),
        (lambda m: m.pop("weights_sha256"), "weights' checksum differs"),
    ],
)
def test_metadata_values_are_checked(exported, tmp_path, edit, message):
    path = with_metadata(exported, tmp_path / "m.onnx", edit)
    with pytest.raises(ob.OnnxBackendError, match=message) as e:
        ob.load_onnx_generator(path)
    assert str(path) in str(e.value)


def test_metadata_json_is_parsed_with_bounds(exported, tmp_path):
    deep = "[" * 100_000 + "]" * 100_000
    path = with_metadata(exported, tmp_path / "deep.onnx", lambda m: None)
    proto = onnx.load(path)
    (entry,) = [p for p in proto.metadata_props if p.key == ob.METADATA_KEY]
    entry.value = deep
    onnx.save(proto, path)
    with pytest.raises(ob.OnnxBackendError, match="nested deeper than 64 levels"):
        ob.load_onnx_generator(path)
