"""ONNX export of a trained ``MTGModel``, for running it without torch (ONNX Runtime).

The exported graph is the whole model, preprocessing included (front-sector column crop and
resampling, range clipping, ``log1p`` scaling and the intensity channels of the 'range'
encoder; the motion compensation and pillar binning of the 'bev' one; the velocity MLP, latent
maps, attention and the 16-step GRU decoder as one ONNX ``GRU`` node); only the intensity's
uint8 -> [0, 1] scaling is left to the runtime. The noise is a graph input, so a runtime draws
it itself and a test can feed torch and ONNX the same draw.

Graph (opset ``OPSET`` = 18, the dynamo exporter ``torch.onnx.export(..., dynamo=True)``)::

    ranges      (B, S, R, W) float32  range images [m], 0 = no return, oldest scan first
    intensity   (B, S, R, W) float32  uint8 intensity / 255, in [0, 1]
    velocities  (B, V, 2)    float32  (v [m/s], w [rad/s]), oldest first
    noise       (B, L) ('dlow' latents) or (B, K, L) ('sample') float32 standard normal
    ->
    trajectories (B, K, T, 2) float32  waypoints [m], robot frame, origin excluded
    confidence   (B, K)       float32  1 / (1 + latent variance)
    [traversability (B, 2, H', W') float32  a model with a head: traversable logit and signed
                                            distance [m] per cell of the metadata's head_grid]

B is dynamic. The model file carries, as the JSON value of its metadata property ``"mtgnav"``
(``onnx_metadata``), what a runtime needs and torch would otherwise supply: format and version,
the input / output names and shapes, the lidar geometry (beam elevations and azimuths), the
sensor and task specs, the model config, the intensity divisor (255) and the fixed noise of
deterministic generation (``MTGModel.generate``), where the weights came from, and
``weights_sha256``, the checksum of the graph's initializers (``safe_load.onnx_weights_sha256``)
that the reader verifies (format version 2; version 1 carried none).

The only model change for export: ``nn.AdaptiveMaxPool2d`` (unsupported by both exporters
when its output size does not divide its input) is swapped, in a copy, for the same pooling
written as static slices; the 'points' encoder (a data-dependent voxel count) is refused.
"""

from __future__ import annotations

import copy
import io
import json
import logging
import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

import mtgnav
from mtgnav import safe_load
from mtgnav._io import atomic_path, writable_file
from mtgnav.config import to_dict
from mtgnav.errors import MtgnavError
from mtgnav.models.model import MTGModel

OPSET = 18  # the ONNX opset of exported models (the dynamo exporter needs >= 18)
FORMAT = "mtgnav-onnx"
FORMAT_VERSION = 2  # 2: the metadata carries weights_sha256
METADATA_KEY = "mtgnav"
INPUTS = ("ranges", "intensity", "velocities", "noise")
OUTPUTS = ("trajectories", "confidence")
HEAD_OUTPUT = "traversability"  # the third output of a model with a traversability head
INTENSITY_DIVISOR = 255.0  # graph intensity = uint8 intensity / INTENSITY_DIVISOR
PARITY_ATOL = 1e-4  # [m] and [-]: the largest ONNX-vs-torch difference an export accepts
EXPORTABLE_ENCODERS = ("range", "bev")

log = logging.getLogger(__name__)


class ExportError(MtgnavError, RuntimeError):
    """A model that cannot be exported, or an export whose outputs differ from torch's."""


class StaticAdaptiveMaxPool2d(nn.Module):
    """``nn.AdaptiveMaxPool2d`` for one fixed input size, as static slices and ``amax``.

    (N, C, H, W) -> (N, C, oh, ow), bin i spanning rows floor(i H / oh) to ceil((i + 1) H / oh)
    (and likewise for columns), exactly as torch's adaptive pooling.
    """

    def __init__(self, in_hw: tuple[int, int], out_hw: tuple[int | None, int | None]) -> None:
        super().__init__()
        (h, w), (oh, ow) = in_hw, out_hw
        oh, ow = oh or h, ow or w
        self.rows = [(i * h // oh, -(-(i + 1) * h // oh)) for i in range(oh)]
        self.cols = [(j * w // ow, -(-(j + 1) * w // ow)) for j in range(ow)]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        rows = [
            torch.cat(
                [x[:, :, r0:r1, c0:c1].amax((-2, -1), keepdim=True) for c0, c1 in self.cols], -1
            )
            for r0, r1 in self.rows
        ]
        return torch.cat(rows, -2)


def output_names(model: MTGModel) -> tuple[str, ...]:
    """The graph outputs of ``model``: OUTPUTS, and HEAD_OUTPUT when it has a head."""
    return OUTPUTS + ((HEAD_OUTPUT,) if model.head is not None else ())


class _Graph(nn.Module):
    """The exported function: (ranges, intensity, velocities, noise) -> (trajectories,
    confidence[, traversability]), i.e. ``MTGModel.forward`` with explicit noise."""

    def __init__(self, model: MTGModel) -> None:
        super().__init__()
        self.model = model

    def forward(
        self,
        ranges: torch.Tensor,
        intensity: torch.Tensor,
        velocities: torch.Tensor,
        noise: torch.Tensor,
    ) -> tuple[torch.Tensor, ...]:
        batch = {"ranges": ranges, "intensity": intensity, "velocities": velocities}
        out = self.model.forward(batch, sample=False, noise=noise)
        if out.traversability is None:
            return out.trajectories, out.confidence
        return out.trajectories, out.confidence, out.traversability


def example_inputs(model: MTGModel, batch: int = 1, seed: int = 0) -> dict[str, np.ndarray]:
    """Plausible graph inputs for ``model`` (a fifth of the beams without return), by name."""
    rng = np.random.default_rng(seed)
    s, v = model.sensor.n_scans, model.sensor.n_velocities
    shape = (batch, s, *model.lidar_shape)
    ranges = rng.uniform(0.5, 40.0, shape).astype(np.float32)
    ranges[rng.random(shape) < 0.2] = 0.0
    intensity = np.where(ranges > 0, rng.integers(1, 256, shape) / 255.0, 0.0).astype(np.float32)
    velocities = np.stack(
        [rng.uniform(0.0, 1.5, (batch, v)), rng.uniform(-0.5, 0.5, (batch, v))], -1
    ).astype(np.float32)
    noise = rng.standard_normal(model.latent.noise_shape(batch)).astype(np.float32)
    return {"ranges": ranges, "intensity": intensity, "velocities": velocities, "noise": noise}


def exportable_copy(model: MTGModel) -> MTGModel:
    """A copy of ``model`` in eval mode whose adaptive max pools are ``StaticAdaptiveMaxPool2d``.

    Raises ExportError for a model whose encoder cannot be exported.
    """
    if model.cfg.encoder not in EXPORTABLE_ENCODERS:
        raise ExportError(
            f"the {model.cfg.encoder!r} lidar encoder cannot be exported to ONNX (its voxel "
            f"count depends on the data); exportable encoders: {list(EXPORTABLE_ENCODERS)}"
        )
    model = copy.deepcopy(model).cpu().eval()
    found: dict[str, tuple[int, int]] = {}
    hooks = [
        module.register_forward_hook(
            lambda m, args, out, name=name: found.__setitem__(name, tuple(args[0].shape[-2:]))
        )
        for name, module in model.named_modules()
        if isinstance(module, nn.AdaptiveMaxPool2d)
    ]
    try:
        x = {k: torch.from_numpy(a) for k, a in example_inputs(model).items()}
        with torch.no_grad():
            model.forward(x, sample=False, noise=x.pop("noise"))
    finally:
        for h in hooks:
            h.remove()
    for name, in_hw in found.items():
        parent_name, _, child = name.rpartition(".")
        parent = model.get_submodule(parent_name)
        pool = getattr(parent, child)
        out_hw = pool.output_size
        out_hw = (out_hw, out_hw) if isinstance(out_hw, int) else tuple(out_hw)
        setattr(parent, child, StaticAdaptiveMaxPool2d(in_hw, out_hw))
    return model


def onnx_metadata(
    model: MTGModel,
    name: str,
    *,
    source: dict[str, Any] | None = None,
    opset: int = OPSET,
) -> dict[str, Any]:
    """The JSON-able metadata stored under ``METADATA_KEY`` in an exported model.

    Everything comes from the model (its ``sensor`` and ``task`` specs, config, fixed noise)
    except ``source``: where the weights came from (checkpoint path, signature, dataset, step).
    """
    sensor, task = model.sensor, model.task
    s, v, k, t = sensor.n_scans, sensor.n_velocities, task.k, task.n_waypoints
    r, w = model.lidar_shape
    geometry = sensor.geometry()
    noise_shape = list(model.latent.noise_shape(1)[1:])
    outputs: dict[str, list] = {"trajectories": ["B", k, t, 2], "confidence": ["B", k]}
    head: dict[str, Any] = {}
    if model.head_grid is not None:
        outputs[HEAD_OUTPUT] = ["B", 2, *model.head_grid.shape]
        head = {"head_grid": to_dict(model.head_grid)}
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "name": name,
        "opset": opset,
        "inputs": {
            "ranges": ["B", s, r, w],
            "intensity": ["B", s, r, w],
            "velocities": ["B", v, 2],
            "noise": ["B", *noise_shape],
        },
        "outputs": outputs,
        **head,
        "n_scans": s,
        "n_velocities": v,
        "k": k,
        "n_waypoints": t,
        "intensity_divisor": INTENSITY_DIVISOR,
        "fixed_noise": model.fixed_noise[0].detach().cpu().numpy().astype(float).tolist(),
        "geometry": {
            "elevations": np.asarray(geometry.elevations, np.float64).tolist(),
            "azimuths": np.asarray(geometry.azimuths, np.float64).tolist(),
        },
        "sensor": to_dict(sensor),
        "task": to_dict(task),
        "model_config": to_dict(model.cfg),
        "source": source or {},
        "mtgnav_version": mtgnav.__version__,
        "torch_version": torch.__version__,
    }


def require_finite_weights(model: nn.Module, name: str) -> None:
    """ExportError naming the tensors of ``model`` that hold NaN or infinite values."""
    bad = sorted(
        k for k, t in model.state_dict().items() if t.is_floating_point() and not t.isfinite().all()
    )
    if bad:
        more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
        raise ExportError(
            f"{name!r}: {len(bad)} tensor(s) hold NaN or infinite weights ({', '.join(bad[:5])}"
            f"{more}); nothing was written"
        )


def _to_onnx(
    graph: nn.Module, inputs: dict[str, np.ndarray], opset: int, outputs: tuple[str, ...]
) -> Any:
    """The ModelProto of ``graph`` traced on ``inputs`` with a dynamic batch axis."""
    args = tuple(torch.from_numpy(inputs[n]) for n in INPUTS)
    batch = torch.export.Dim("batch", min=1, max=4096)
    shapes = {n: {0: batch} for n in INPUTS}
    quiet = logging.getLogger("torch.onnx")  # "torchvision is not installed" and the like
    level = quiet.level
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        quiet.setLevel(logging.ERROR)
        try:
            program = torch.onnx.export(
                graph,
                args,
                input_names=list(INPUTS),
                output_names=list(outputs),
                opset_version=opset,
                dynamo=True,
                dynamic_shapes=shapes,
                optimize=True,
                verbose=False,
            )
        except Exception as e:  # the exporter raises many types; name the cause in one line
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ExportError(f"torch.onnx.export failed: {first}") from e
        finally:
            quiet.setLevel(level)
    return program.model_proto


def check_parity(onnx_bytes: bytes, model: MTGModel, inputs: dict[str, np.ndarray]) -> float:
    """Largest |ONNX - torch| over every output (trajectories, confidence and a head's grid)
    for the same inputs and noise."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    session = ort.InferenceSession(onnx_bytes, opts, providers=["CPUExecutionProvider"])
    got = session.run(list(output_names(model)), inputs)
    batch = {k: torch.from_numpy(inputs[k]) for k in ("ranges", "intensity", "velocities")}
    ref = model.generate(batch, noise=torch.from_numpy(inputs["noise"]))
    want = [ref.trajectories.numpy(), ref.confidence.numpy()]
    if ref.traversability is not None:
        want.append(ref.traversability.numpy())
    return max(float(np.abs(g - w).max()) for g, w in zip(got, want, strict=True))


def export_onnx(
    model: MTGModel,
    out: str | os.PathLike,
    *,
    name: str,
    source: dict[str, Any] | None = None,
    opset: int = OPSET,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Export ``model`` to the ONNX file ``out`` (written atomically) and verify it.

    The file is written only when ONNX Runtime reproduces torch's outputs to ``PARITY_ATOL``
    on a probe batch of two (random noise) and on a batch of one with the fixed noise. A model
    with non-finite weights is refused, and so is an existing ``out`` unless ``overwrite``.
    Returns the metadata written, plus "parity_max_abs" (the largest difference seen).
    """
    import onnx

    if opset < 18:
        raise ExportError(f"opset {opset} is too old: the exporter writes opset 18 or newer")
    out = writable_file(out)  # a folder or an unwritable place fails now, not after the export
    if out.exists() and not overwrite:
        raise ExportError(f"{out} exists; pass --overwrite to replace it")
    require_finite_weights(model, name)
    exportable = exportable_copy(model)
    inputs = example_inputs(exportable, batch=2)
    proto = _to_onnx(_Graph(exportable), inputs, opset, output_names(model))
    meta = onnx_metadata(model, name, source=source, opset=opset)
    meta["weights_sha256"] = safe_load.onnx_weights_sha256(proto.graph)
    entry = proto.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(meta, sort_keys=True)
    proto.producer_name, proto.producer_version = "mtgnav", mtgnav.__version__
    proto.doc_string = f"mtgnav {name}: K trajectories from lidar scans and velocities"
    onnx.checker.check_model(proto)
    buffer = io.BytesIO()
    onnx.save_model(proto, buffer)
    data = buffer.getvalue()
    fixed = example_inputs(exportable, batch=1, seed=1)
    fixed["noise"] = model.fixed_noise.cpu().numpy().astype(np.float32)
    error = max(check_parity(data, model, inputs), check_parity(data, model, fixed))
    if not math.isfinite(error) or error > PARITY_ATOL:
        raise ExportError(
            f"the exported {name!r} differs from torch by {error:.3g} (> {PARITY_ATOL:g}); "
            "nothing was written"
        )
    with atomic_path(out) as tmp:
        tmp.write_bytes(data)
    log.debug("wrote %s (%d bytes, opset %d, parity %.2g)", out, len(data), opset, error)
    return {**meta, "parity_max_abs": error, "bytes": len(data)}


def export_checkpoint(
    checkpoint: str | os.PathLike,
    out: str | os.PathLike,
    name: str | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Export a checkpoint folder (or a shipped name: 'mtg', 'mtg1', 'dlow', 'cvae') to ``out``
    (an existing file only with ``overwrite``; a checkpoint with non-finite weights is refused
    by ``load_model``). Returns what ``export_onnx`` returns.
    """
    from mtgnav.models.checkpoint import load_model
    from mtgnav.models.generator import SHIPPED_NAMES, shipped_checkpoint

    key = os.fspath(checkpoint)
    path = shipped_checkpoint(key) if key in SHIPPED_NAMES and not Path(key).exists() else key
    if not Path(path).exists():
        raise ExportError(
            f"no checkpoint at {key!r}: pass a checkpoint folder or one of {list(SHIPPED_NAMES)}"
            " (the classical peers, e.g. geometric, have no model to export)"
        )
    model, meta = load_model(path)
    source = {
        "checkpoint": str(Path(path).resolve()),
        "model_signature": meta.model_signature,
        "dataset": meta.dataset.manifest_id,
        "step": meta.step,
        "variant": meta.variant,
    }
    name = name or (key if key in SHIPPED_NAMES else meta.variant)  # as LearnedGenerator names it
    return export_onnx(model, out, name=name, source=source, overwrite=overwrite)
