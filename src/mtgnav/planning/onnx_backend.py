"""Run an exported generator (``mtgnav export``) with ONNX Runtime: numpy in, numpy out, no torch.

``load_onnx_generator("mtg.onnx")`` gives an ``OnnxGenerator``, a trajectory generator like the
torch one (``.name``, ``.generate(obs) -> Generated``, ``.sensor``, ``.task``), which is what
``Planner(..., backend="onnx")`` runs. Everything it needs besides the graph comes from the
file's ``"mtgnav"`` metadata (JSON, see ``mtgnav.models.export``): the lidar geometry the
observation must match, the sensor and task specs, the intensity divisor and the fixed noise that
makes generation deterministic, exactly as ``MTGModel.generate`` does. The noise is a graph
input: ``generate(obs, noise=...)`` takes an explicit draw, ``generate(obs, rng=...)`` draws
one with numpy.

This module imports neither torch nor ``mtgnav.models`` (a test checks ``sys.modules``), so a
process that only plans with it stays small. ``pretrained_onnx(name)`` exports a shipped model
once, in a separate process, into a cache folder (``$MTGNAV_CACHE``, default
``~/.cache/mtgnav``) and returns the file.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mtgnav import safe_load
from mtgnav.config import ConfigError, from_dict
from mtgnav.errors import MtgnavError
from mtgnav.generators.api import Generated, TraversabilityGrid
from mtgnav.sensors.scan import Observation, ObservationError
from mtgnav.spec import LidarGeometry, SensorSpec, TaskSpec
from mtgnav.world.localgrid import LocalGridConfig

FORMAT = "mtgnav-onnx"  # must equal mtgnav.models.export.FORMAT (a test checks)
FORMAT_VERSIONS = (2,)  # metadata versions this reader understands (1 carried no checksum)
MAX_BYTES = 2**31  # an ONNX file (protobuf) is at most 2 GiB
MAX_NOISE = 1_000_000  # values of one noise input
METADATA_KEY = "mtgnav"
INPUTS = ("ranges", "intensity", "velocities", "noise")
OUTPUTS = ("trajectories", "confidence")
HEAD_OUTPUT = "traversability"  # must equal mtgnav.models.export.HEAD_OUTPUT
SHIPPED = Path(__file__).resolve().parent.parent / "assets" / "checkpoints"


class OnnxBackendError(MtgnavError, RuntimeError):
    """An ONNX file that is missing, unreadable, not an mtgnav export, or of another version;
    or onnxruntime missing."""


@dataclass(frozen=True)
class OnnxModelInfo:
    """The parsed ``"mtgnav"`` metadata of an exported model.

    Attributes:
        name: the generator's name (e.g. "mtg").
        opset: ONNX opset of the graph.
        geometry: beam directions the model was trained on; observations must match them.
        sensor, task: the specs the model was trained for.
        n_scans, n_velocities, k, n_waypoints: S, V, K, T.
        noise_shape: per-sample noise shape, (L,) ('dlow') or (K, L) ('sample').
        fixed_noise: (1, *noise_shape) float32, the noise of deterministic generation.
        intensity_divisor: graph intensity = uint8 intensity / this (255).
        head_grid: the grid of the traversability head's output, or None without a head.
        raw: the whole metadata dict (model config, source checkpoint, versions).
    """

    name: str
    opset: int
    geometry: LidarGeometry
    sensor: SensorSpec
    task: TaskSpec
    n_scans: int
    n_velocities: int
    k: int
    n_waypoints: int
    noise_shape: tuple[int, ...]
    fixed_noise: np.ndarray
    intensity_divisor: float
    head_grid: LocalGridConfig | None
    raw: dict[str, Any]

    @classmethod
    def from_metadata(cls, meta: dict[str, Any], where: str) -> OnnxModelInfo:
        """Parse and check the metadata dict of the file ``where`` (named in errors)."""
        if meta.get("format") != FORMAT:
            raise OnnxBackendError(
                f"{where}: not an mtgnav export (metadata format {meta.get('format')!r}, "
                f"expected {FORMAT!r}); make one with `mtgnav export`"
            )
        if meta.get("version") not in FORMAT_VERSIONS:
            raise OnnxBackendError(
                f"{where}: export format version {meta.get('version')!r} is not one this "
                f"mtgnav reads ({list(FORMAT_VERSIONS)}); re-export it with this version"
            )
        try:
            geo = meta["geometry"]
            geometry = LidarGeometry(
                np.asarray(geo["elevations"], np.float64), np.asarray(geo["azimuths"], np.float64)
            )
            sensor = SensorSpec.from_dict(meta["sensor"]) if meta.get("sensor") else SensorSpec()
            task = TaskSpec.from_dict(meta["task"]) if meta.get("task") else TaskSpec()
            noise_shape = tuple(int(n) for n in meta["inputs"]["noise"][1:])
            if not (noise_shape and min(noise_shape) >= 1 and np.prod(noise_shape) <= MAX_NOISE):
                raise ValueError(f"noise shape {noise_shape} (at most {MAX_NOISE:,} values)")
            fixed = np.asarray(meta["fixed_noise"], np.float32).reshape(1, *noise_shape)
            head = meta.get("head_grid")
            head_grid = None if head is None else from_dict(LocalGridConfig, head, "head_grid")
            return cls(
                name=str(meta["name"]),
                opset=int(meta["opset"]),
                geometry=geometry,
                sensor=sensor,
                task=task,
                n_scans=int(meta["n_scans"]),
                n_velocities=int(meta["n_velocities"]),
                k=int(meta["k"]),
                n_waypoints=int(meta["n_waypoints"]),
                noise_shape=noise_shape,
                fixed_noise=fixed,
                intensity_divisor=float(meta["intensity_divisor"]),
                head_grid=head_grid,
                raw=meta,
            )
        except (KeyError, TypeError, ValueError, ConfigError) as e:
            raise OnnxBackendError(f"{where}: malformed mtgnav metadata ({e!r})") from e

    def check(self, where: str) -> None:
        """OnnxBackendError naming ``where`` and the value unless the metadata agree with
        themselves: counts and shapes with the specs, a finite positive intensity divisor, a
        finite fixed noise and a name of printable text."""
        s, v, k, t = (
            self.sensor.n_scans,
            self.sensor.n_velocities,
            self.task.k,
            self.task.n_waypoints,
        )
        r, w = self.sensor.shape
        inputs, outputs = self.raw.get("inputs"), self.raw.get("outputs")
        expected = {
            "n_scans": (self.n_scans, s),
            "n_velocities": (self.n_velocities, v),
            "k": (self.k, k),
            "n_waypoints": (self.n_waypoints, t),
            "geometry (rings, columns)": (self.geometry.shape, (r, w)),
            "inputs.ranges": (
                inputs.get("ranges") if isinstance(inputs, dict) else None,
                ["B", s, r, w],
            ),
            "inputs.intensity": (
                inputs.get("intensity") if isinstance(inputs, dict) else None,
                ["B", s, r, w],
            ),
            "inputs.velocities": (
                inputs.get("velocities") if isinstance(inputs, dict) else None,
                ["B", v, 2],
            ),
            "outputs.trajectories": (
                outputs.get("trajectories") if isinstance(outputs, dict) else None,
                ["B", k, t, 2],
            ),
            "outputs.confidence": (
                outputs.get("confidence") if isinstance(outputs, dict) else None,
                ["B", k],
            ),
            f"outputs.{HEAD_OUTPUT}": (
                outputs.get(HEAD_OUTPUT) if isinstance(outputs, dict) else None,
                None if self.head_grid is None else ["B", 2, *self.head_grid.shape],
            ),
        }
        for key, (found, want) in expected.items():
            if found != want:
                raise OnnxBackendError(
                    f"{where}: metadata {key} is {found!r}, but its sensor and task specs make "
                    f"it {want!r}; the file is damaged or was altered"
                )
        if not self.geometry.same_as(self.sensor.geometry()):
            raise OnnxBackendError(
                f"{where}: metadata geometry differs from its sensor spec's beam directions"
            )
        d = self.intensity_divisor
        if not (np.isfinite(d) and d > 0):
            raise OnnxBackendError(
                f"{where}: metadata intensity_divisor must be finite and > 0, got {d!r}"
            )
        if not np.all(np.isfinite(self.fixed_noise)):
            raise OnnxBackendError(f"{where}: metadata fixed_noise holds NaN or infinite values")
        if not (0 < len(self.name) <= 200 and self.name.isprintable()):
            raise OnnxBackendError(
                f"{where}: metadata name must be 1 to 200 printable characters, got "
                f"{self.name[:40]!r}"
            )


def _import_ort() -> Any:
    try:
        import onnxruntime
    except ImportError as e:  # pragma: no cover - onnxruntime is a dependency
        raise OnnxBackendError("the ONNX backend needs onnxruntime: pip install onnxruntime") from e
    return onnxruntime


class OnnxGenerator:
    """An exported generator run by ONNX Runtime on the CPU; see the module docstring.

    Args:
        path: the ``.onnx`` file written by ``mtgnav export``.
        threads: ONNX Runtime intra-op threads (1 = one core, what the benchmarks use).
    """

    def __init__(self, path: str | os.PathLike, threads: int = 1) -> None:
        ort = _import_ort()
        self.path = Path(path)
        if not self.path.is_file():
            raise OnnxBackendError(f"{self.path}: no such ONNX file; make one with `mtgnav export`")
        data = safe_load.read_bounded(self.path, OnnxBackendError, MAX_BYTES)
        self.info = self._verified_info(data)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = max(1, int(threads))
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own types for unreadable files
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise OnnxBackendError(f"{self.path}: ONNX Runtime cannot load it: {first}") from e
        names = tuple(i.name for i in self.session.get_inputs())
        outputs = tuple(o.name for o in self.session.get_outputs())
        self.outputs = OUTPUTS + ((HEAD_OUTPUT,) if self.info.head_grid is not None else ())
        if names != INPUTS or outputs[: len(self.outputs)] != self.outputs:
            raise OnnxBackendError(
                f"{self.path}: graph inputs {list(names)} / outputs {list(outputs)}, expected "
                f"{list(INPUTS)} / {list(self.outputs)}"
            )
        self.name = self.info.name
        self.threads = threads

    @property
    def sensor(self) -> SensorSpec:
        return self.info.sensor

    @property
    def task(self) -> TaskSpec:
        return self.info.task

    @property
    def geometry(self) -> LidarGeometry:
        return self.info.geometry

    def inputs(
        self,
        obs: Observation,
        noise: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> dict[str, np.ndarray]:
        """The graph inputs for one observation, each with a batch axis of 1.

        ranges, intensity (1, S, R, W) float32 (intensity scaled to [0, 1]); velocities
        (1, V, 2); noise (1, *noise_shape): ``noise`` if given, else a standard-normal draw of
        ``rng`` if given, else the fixed noise (deterministic, as the torch backend).
        """
        info = self.info
        obs.validate(info.n_scans, info.n_velocities)
        if not obs.geometry.same_as(info.geometry):
            raise ObservationError(
                f"the observation's lidar geometry {obs.geometry.shape} differs from the one "
                f"{self.name!r} was trained on {info.geometry.shape}: bin the cloud with the "
                "model's sensor spec (generator.sensor)"
            )
        if noise is None:
            noise = info.fixed_noise if rng is None else rng.standard_normal(info.noise_shape)
        noise = np.asarray(noise, np.float32)
        if noise.shape == info.noise_shape:
            noise = noise[None]
        if noise.shape != (1, *info.noise_shape) or not np.all(np.isfinite(noise)):
            raise ObservationError(
                f"noise must be finite with shape {info.noise_shape}, got {noise.shape}"
            )
        divisor = np.float32(info.intensity_divisor)
        return {
            "ranges": np.ascontiguousarray(obs.ranges, dtype=np.float32)[None],
            "intensity": (obs.intensity.astype(np.float32) / divisor)[None],
            "velocities": np.ascontiguousarray(obs.velocities, dtype=np.float32)[None],
            "noise": np.ascontiguousarray(noise),
        }

    def _verified_info(self, data: bytes) -> OnnxModelInfo:
        """The parsed ``"mtgnav"`` metadata of the ONNX file's bytes ``data`` after checking its
        values (``OnnxModelInfo.check``) and that the weights' checksum it records matches the
        graph's initializers: a damaged copy or altered weights are refused before ONNX Runtime
        sees the file."""
        import onnx
        from google.protobuf.message import DecodeError

        try:
            proto = onnx.load_model_from_string(data)
        except (DecodeError, ValueError, RuntimeError) as e:
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise OnnxBackendError(
                f"{self.path}: cannot load it: not an ONNX model ({first})"
            ) from e
        props = {p.key: p.value for p in proto.metadata_props}
        if METADATA_KEY not in props:
            raise OnnxBackendError(
                f"{self.path}: no {METADATA_KEY!r} metadata: not written by `mtgnav export`"
            )
        meta = safe_load.loads_json(
            props[METADATA_KEY], f"{self.path}: the {METADATA_KEY!r} metadata", OnnxBackendError
        )
        if not isinstance(meta, dict):
            raise OnnxBackendError(f"{self.path}: the {METADATA_KEY!r} metadata is not an object")
        info = OnnxModelInfo.from_metadata(meta, str(self.path))
        info.check(str(self.path))
        recorded = meta.get("weights_sha256")
        try:
            actual = safe_load.onnx_weights_sha256(proto.graph)
        except (ValueError, TypeError) as e:
            raise OnnxBackendError(f"{self.path}: unreadable weights ({e})") from e
        if recorded != actual:
            raise OnnxBackendError(
                f"{self.path}: the weights' checksum differs from the one recorded at export; "
                "the file is damaged or was altered (export it again)"
            )
        return info

    def run(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """Run the graph on a batch: (trajectories (B, K, T, 2), confidence (B, K)), and the
        head's grid (B, 2, H', W') (logit, signed distance [m]) for a model with one."""
        return tuple(self.session.run(list(self.outputs), inputs))

    def generate(
        self,
        obs: Observation,
        noise: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> Generated:
        """K trajectories (K, T, 2) [m] and confidences (K,) for one observation, and the
        predicted traversability grid of a model with a head."""
        got = self.run(self.inputs(obs, noise, rng))
        grid = None
        if self.info.head_grid is not None:
            head = got[2][0]
            grid = TraversabilityGrid(head[0], head[1], self.info.head_grid.frame)
        return Generated(got[0][0], got[1][0], grid)


def load_onnx_generator(path: str | os.PathLike, threads: int = 1) -> OnnxGenerator:
    """Open an exported model (``mtgnav export``) as a generator run by ONNX Runtime."""
    return OnnxGenerator(path, threads=threads)


def cache_dir() -> Path:
    """Where exports of shipped models are cached: ``$MTGNAV_CACHE/onnx`` (default
    ``~/.cache/mtgnav/onnx``)."""
    root = os.environ.get("MTGNAV_CACHE") or Path.home() / ".cache" / "mtgnav"
    return Path(root) / "onnx"


def pretrained_onnx(name: str, checkpoint: str | os.PathLike | None = None) -> Path:
    """The ONNX file of a shipped model (or of ``checkpoint``), exported once and cached.

    The cache key is a hash of the checkpoint's files and the export format version, so new
    weights (or a new format) get a new export. The
    export runs ``mtgnav export`` in a child process: torch is loaded there, never here.
    """
    folder = Path(checkpoint) if checkpoint is not None else SHIPPED / name
    meta = folder / "checkpoint.json"
    if not meta.is_file():
        raise OnnxBackendError(
            f"no checkpoint for {name!r} at {folder}: pass a checkpoint folder or a shipped name "
            f"({sorted(p.name for p in SHIPPED.iterdir() if (p / 'checkpoint.json').is_file())})"
        )
    digest = hashlib.sha256(f"format {FORMAT_VERSIONS[-1]}".encode())
    for f in sorted(folder.iterdir()):
        if f.is_file() and not f.name.startswith("."):
            digest.update(f.name.encode() + b"\0" + f.read_bytes())
    out = cache_dir() / f"{name}-{digest.hexdigest()[:16]}.onnx"
    if out.is_file():
        return out
    cmd = [sys.executable, "-m", "mtgnav.cli", "export", "--generator", str(folder)]
    cmd += ["--name", name, "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not out.is_file():
        tail = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise OnnxBackendError(f"exporting {name!r} to {out} failed: {tail}")
    return out
