"""ONNX export: ONNX Runtime reproduces torch to 1e-4 for the same noise (tiny models of both
latent kinds, and the shipped ``mtg``), the file carries the specs, pools export exactly, a
model that cannot be exported is refused, and a failed export writes nothing."""

import json

import numpy as np
import onnx
import pytest
import torch

from mtgnav.config import from_dict, to_dict
from mtgnav.models import MTGModel, observation_to_batch
from mtgnav.models import export as ex
from mtgnav.models.config import PRESETS, ModelConfig, tiny_sizes
from mtgnav.planning import onnx_backend as ob
from mtgnav.sensors.scan import Observation, ObservationError
from mtgnav.spec import SensorSpec, TaskSpec

TOL = 1e-4  # the parity bound [m] / [-]
SENSOR = SensorSpec(azimuth_resolution_deg=2.0)  # 16 x 180 range images: a fast tiny model


def tiny_model(preset: str, seed: int = 0, **fields) -> MTGModel:
    cfg = from_dict(ModelConfig, {**to_dict(PRESETS[preset][0]), **tiny_sizes(), **fields})
    torch.manual_seed(seed)
    model = MTGModel(cfg, SENSOR, TaskSpec(k=4, n_waypoints=12)).eval()
    with torch.no_grad():  # larger weights than the default init, so that paths differ a lot
        for p in model.parameters():
            p.mul_(1.5)
    return model


def observation(sensor: SensorSpec, seed: int = 0) -> Observation:
    """Random ranges (a fifth of the beams without return), intensity and a turning drive."""
    rng = np.random.default_rng(seed)
    shape = (sensor.n_scans, *sensor.shape)
    ranges = rng.uniform(0.5, 30.0, shape).astype(np.float32)
    ranges[rng.random(shape) < 0.2] = 0.0
    intensity = np.where(ranges > 0, rng.integers(1, 256, shape), 0).astype(np.uint8)
    velocities = np.tile(np.array([[1.2, 0.3]], np.float32), (sensor.n_velocities, 1))
    return Observation(ranges, intensity, velocities, sensor.geometry())


def torch_generate(model: MTGModel, obs: Observation, noise: np.ndarray | None):
    out = model.generate(
        observation_to_batch(obs, model.sensor),
        noise=None if noise is None else torch.from_numpy(noise)[None],
    )
    return out.trajectories[0].numpy(), out.confidence[0].numpy()


BEV = dict(encoder="bev", bev_resolution=1.0, bev_convs=((8, 3, 2, 2), (8, 3, 2, 2)))


# 'dlow' latents (B, L) and 'sample' ones (B, K, L); the range encoder and the bev one
@pytest.mark.parametrize("preset,fields", [("mtg", {}), ("cvae", {}), ("mtg", BEV)])
def test_onnx_matches_torch_for_the_same_noise(preset, fields, tmp_path):
    model = tiny_model(preset, **fields)
    meta = ex.export_onnx(model, tmp_path / "m.onnx", name=f"tiny-{preset}")
    assert meta["parity_max_abs"] <= TOL
    gen = ob.load_onnx_generator(tmp_path / "m.onnx")
    rng = np.random.default_rng(1)
    for seed in range(3):
        obs = observation(SENSOR, seed)
        noise = rng.standard_normal(gen.info.noise_shape).astype(np.float32)
        got = gen.generate(obs, noise=noise)
        want_t, want_c = torch_generate(model, obs, noise)
        assert got.trajectories.shape == (4, 12, 2)
        np.testing.assert_allclose(got.trajectories, want_t, atol=TOL, rtol=0)
        np.testing.assert_allclose(got.confidence, want_c, atol=TOL, rtol=0)
        # without noise both use the model's fixed noise: deterministic generation agrees too
        fixed = gen.generate(obs)
        want_t, want_c = torch_generate(model, obs, None)
        np.testing.assert_allclose(fixed.trajectories, want_t, atol=TOL, rtol=0)
        np.testing.assert_allclose(fixed.confidence, want_c, atol=TOL, rtol=0)
    # the noise matters (else "the same noise" would be vacuous)
    other = gen.generate(obs, noise=noise + 1.0).trajectories
    assert np.abs(other - got.trajectories).max() > 10 * TOL


def test_batch_axis_is_dynamic(tmp_path):
    model = tiny_model("mtg", seed=2)
    ex.export_onnx(model, tmp_path / "m.onnx", name="tiny")
    gen = ob.load_onnx_generator(tmp_path / "m.onnx")
    inputs = ex.example_inputs(model, batch=3, seed=5)
    trajectories, confidence, grid = gen.run(inputs)
    batch = {k: torch.from_numpy(v) for k, v in inputs.items() if k != "noise"}
    ref = model.generate(batch, noise=torch.from_numpy(inputs["noise"]))
    assert trajectories.shape == (3, 4, 12, 2)
    assert grid.shape == (3, 2, *model.head_grid.shape)
    np.testing.assert_allclose(trajectories, ref.trajectories.numpy(), atol=TOL, rtol=0)
    np.testing.assert_allclose(confidence, ref.confidence.numpy(), atol=TOL, rtol=0)
    np.testing.assert_allclose(grid, ref.traversability.numpy(), atol=TOL, rtol=0)


def test_the_head_is_a_third_output_with_its_grid_in_the_metadata(tmp_path):
    with_head = tiny_model("mtg")
    without = tiny_model("mtg", traversability_head=False)
    ex.export_onnx(with_head, tmp_path / "h.onnx", name="h")
    ex.export_onnx(without, tmp_path / "n.onnx", name="n")
    gen_h, gen_n = (
        ob.load_onnx_generator(tmp_path / "h.onnx"),
        ob.load_onnx_generator(tmp_path / "n.onnx"),
    )
    assert gen_h.info.head_grid == with_head.head_grid and gen_n.info.head_grid is None
    obs = observation(SENSOR)
    got = gen_h.generate(obs).traversability
    want = with_head.generate(observation_to_batch(obs, SENSOR)).traversability[0].numpy()
    assert got.frame == with_head.head_grid.frame
    np.testing.assert_allclose(got.logits, want[0], atol=TOL, rtol=0)
    np.testing.assert_allclose(got.sdf, want[1], atol=TOL, rtol=0)
    assert gen_n.generate(obs).traversability is None
    assert len(gen_n.run(ex.example_inputs(without))) == 2


def test_file_carries_specs_geometry_and_opset(tmp_path):
    model = tiny_model("mtg")
    ex.export_onnx(model, tmp_path / "m.onnx", name="tiny", source={"step": 7})
    proto = onnx.load(tmp_path / "m.onnx")
    assert [o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")] == [ex.OPSET]
    assert ex.OPSET == 18
    assert [i.name for i in proto.graph.input] == list(ex.INPUTS)
    assert [o.name for o in proto.graph.output] == [*ex.OUTPUTS, ex.HEAD_OUTPUT]
    meta = json.loads({p.key: p.value for p in proto.metadata_props}[ex.METADATA_KEY])
    assert meta["source"] == {"step": 7}
    info = ob.load_onnx_generator(tmp_path / "m.onnx").info
    assert info.sensor == SENSOR and info.task == TaskSpec(k=4, n_waypoints=12)
    assert info.geometry.same_as(SENSOR.geometry())
    assert (info.n_scans, info.n_velocities, info.k, info.n_waypoints) == (3, 10, 4, 12)
    assert info.noise_shape == (model.cfg.latent_dim,)
    assert info.intensity_divisor == 255
    assert from_dict(ModelConfig, meta["model_config"]) == model.cfg
    # the reader and the writer agree on the format
    assert (ob.FORMAT, ob.METADATA_KEY, ob.INPUTS, ob.OUTPUTS) == (
        ex.FORMAT,
        ex.METADATA_KEY,
        ex.INPUTS,
        ex.OUTPUTS,
    )
    assert ex.FORMAT_VERSION in ob.FORMAT_VERSIONS


@pytest.mark.parametrize("in_hw,out_hw", [((1, 37), (1, 16)), ((5, 9), (2, 4)), ((4, 8), (2, 4))])
def test_static_pool_equals_adaptive_max_pool(in_hw, out_hw):
    x = torch.randn(2, 3, *in_hw)
    want = torch.nn.AdaptiveMaxPool2d(out_hw)(x)
    assert torch.equal(ex.StaticAdaptiveMaxPool2d(in_hw, out_hw)(x), want)


def test_points_encoder_is_refused_by_name(tmp_path):
    with pytest.raises(ex.ExportError, match="'points' lidar encoder"):
        ex.export_onnx(tiny_model("mtg", encoder="points"), tmp_path / "m.onnx", name="p")
    assert not (tmp_path / "m.onnx").exists()


def test_failed_parity_writes_nothing_and_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "m.onnx"
    out.write_bytes(b"old")
    monkeypatch.setattr(ex, "PARITY_ATOL", -1.0)  # no export can pass
    with pytest.raises(ex.ExportError, match="differs from torch"):
        ex.export_onnx(tiny_model("mtg"), out, name="tiny", overwrite=True)
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.onnx"]


def test_backend_refuses_foreign_files_and_mismatched_inputs(tmp_path):
    with pytest.raises(ob.OnnxBackendError, match="no such ONNX file"):
        ob.load_onnx_generator(tmp_path / "missing.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(ob.OnnxBackendError, match="cannot load"):
        ob.load_onnx_generator(tmp_path / "junk.onnx")
    x = onnx.helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [1])
    y = onnx.helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1])
    graph = onnx.helper.make_graph([onnx.helper.make_node("Relu", ["x"], ["y"])], "g", [x], [y])
    onnx.save(onnx.helper.make_model(graph), tmp_path / "plain.onnx")
    with pytest.raises(ob.OnnxBackendError, match="not written by `mtgnav export`"):
        ob.load_onnx_generator(tmp_path / "plain.onnx")

    model = tiny_model("mtg")
    ex.export_onnx(model, tmp_path / "m.onnx", name="tiny")
    gen = ob.load_onnx_generator(tmp_path / "m.onnx")
    with pytest.raises(ObservationError, match="lidar geometry"):
        gen.generate(observation(SensorSpec(azimuth_resolution_deg=1.0)))
    with pytest.raises(ObservationError, match="noise must be finite with shape"):
        gen.generate(observation(SENSOR), noise=np.zeros(3, np.float32))
    a = gen.generate(observation(SENSOR), rng=np.random.default_rng(0)).trajectories
    b = gen.generate(observation(SENSOR), rng=np.random.default_rng(0)).trajectories
    np.testing.assert_array_equal(a, b)  # numpy draws the noise: seeded, reproducible


def test_export_refuses_non_finite_weights_and_writes_nothing(tmp_path):
    model = tiny_model("mtg")
    with torch.no_grad():
        model.velocity[0].weight[0, 0] = float("inf")
    with pytest.raises(ex.ExportError, match=r"1 tensor\(s\) hold NaN or infinite weights \(velo"):
        ex.export_onnx(model, tmp_path / "inf.onnx", name="inf")
    assert list(tmp_path.iterdir()) == []


def test_export_replaces_a_file_only_when_asked(tmp_path):
    out = tmp_path / "m.onnx"
    out.write_bytes(b"keep me")
    with pytest.raises(ex.ExportError, match="exists; pass --overwrite to replace it"):
        ex.export_onnx(tiny_model("mtg"), out, name="tiny")
    assert out.read_bytes() == b"keep me"
    ex.export_onnx(tiny_model("mtg"), out, name="tiny", overwrite=True)
    assert ob.load_onnx_generator(out).name == "tiny"
