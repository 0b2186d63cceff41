"""Reading checkpoints: a model back from its folder, with the specs it was trained for.

A checkpoint folder (written by ``mtgnav.training.checkpoint.save_checkpoint``) holds
``model.safetensors``, ``config.yaml`` and ``checkpoint.json``: format and version, the training
config, the dataset it was trained on (manifest id, ``TaskSpec``, ``SensorSpec``, local grid),
step, epoch, metrics, the model signature and the size and SHA-256 of every other file.

This module is what a process that only plans needs: it imports neither ``mtgnav.training`` nor
DDP, DataLoader or TensorBoard. ``load_model(path)`` rebuilds the model from
``checkpoint.json`` alone (``make_model(config.model, sensor, task, grid)``), verifies every
file's checksum and loads the weights.

Format versions: 2 stores ``dataset.task`` and ``dataset.sensor``. Version 1 (the shipped
weights) kept K, the waypoints, the scan and velocity counts and periods, the max range and
the mount height in ``config.model`` and the beam directions in ``dataset.lidar_geometry``;
``migrate_v1`` turns it into version 2 on reading (task and sensor from those values, the rest
from the spec defaults the v1 runs used; a beam layout other than the default is refused).
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file
from torch import nn

import mtgnav
from mtgnav import safe_load
from mtgnav._io import sha256_file
from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.errors import MtgnavError
from mtgnav.models.config import ModelConfig
from mtgnav.models.model import MTGModel, make_model
from mtgnav.spec import LidarGeometry, SensorSpec, TaskSpec, spec_mismatch
from mtgnav.world.localgrid import LocalGridConfig

log = logging.getLogger(__name__)

FORMAT = "mtgnav-checkpoint"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
META = "checkpoint.json"
WEIGHTS = "model.safetensors"
OPTIMIZER = "optimizer.safetensors"
OPTIMIZER_META = "optimizer.json"
STATE = "state.safetensors"
CONFIG = "config.yaml"
_MAX_LISTED = 5  # mismatches named in an error message

# ModelConfig fields of format version 1 that the specs now hold: field -> (spec, spec field).
V1_MODEL_FIELDS = {
    "k": ("task", "k"),
    "n_waypoints": ("task", "n_waypoints"),
    "n_scans": ("sensor", "n_scans"),
    "n_velocities": ("sensor", "n_velocities"),
    "scan_period": ("sensor", "scan_period"),
    "velocity_period": ("sensor", "velocity_period"),
    "max_range": ("sensor", "max_range"),
    "mount_height": ("sensor", "mount_height"),
}


class CheckpointError(MtgnavError, RuntimeError):
    """A checkpoint is missing, corrupt, of another format, or of another model or sensor."""


@dataclass(frozen=True)
class DatasetInfo:
    """What a model needs to know about its data: the dataset id, the specs and the local grid."""

    manifest_id: str
    task: TaskSpec
    sensor: SensorSpec
    grid: LocalGridConfig

    @property
    def geometry(self) -> LidarGeometry:
        return self.sensor.geometry()

    @classmethod
    def of(cls, dataset: Any) -> DatasetInfo:
        """Read ``manifest_id``, ``task``, ``sensor`` and ``grid`` off a dataset."""
        return cls(str(dataset.manifest_id), dataset.task, dataset.sensor, dataset.grid)

    def to_json(self) -> dict[str, Any]:
        return {
            "manifest_id": self.manifest_id,
            "task": to_dict(self.task),
            "sensor": to_dict(self.sensor),
            "grid": to_dict(self.grid),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], where: str = "dataset") -> DatasetInfo:
        return cls(
            manifest_id=str(data["manifest_id"]),
            task=TaskSpec.from_dict(data["task"], where=f"{where}.task"),
            sensor=SensorSpec.from_dict(data["sensor"], where=f"{where}.sensor"),
            grid=from_dict(LocalGridConfig, data["grid"], where=f"{where}.grid"),
        )


@dataclass
class ModelMeta:
    """The parsed ``checkpoint.json`` of a checkpoint folder, as far as the model needs it.

    ``raw`` is the whole JSON (migrated to the current format version); the training package
    reads its training config from ``raw["config"]``.
    """

    path: Path
    variant: str
    model: ModelConfig
    dataset: DatasetInfo
    step: int
    epoch: int
    metrics: dict[str, float]
    model_signature: str
    mtgnav_version: str
    format_version: int
    state: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def task(self) -> TaskSpec:
        return self.dataset.task

    @property
    def sensor(self) -> SensorSpec:
        return self.dataset.sensor

    @property
    def grid(self) -> LocalGridConfig:
        return self.dataset.grid

    @property
    def has_optimizer(self) -> bool:
        return OPTIMIZER in self.raw.get("files", {})

    def require_specs(
        self, task: TaskSpec | None = None, sensor: SensorSpec | None = None, what: str = "data"
    ) -> None:
        """CheckpointError naming every differing field unless the checkpoint was trained for
        ``task`` and ``sensor`` (None: not checked); ``what`` names the other side."""
        require_specs(self.dataset, self.path, task, sensor, what)


def require_specs(
    trained: DatasetInfo,
    where: str | Path,
    task: TaskSpec | None = None,
    sensor: SensorSpec | None = None,
    what: str = "data",
) -> None:
    """CheckpointError (naming ``where`` and every differing field) unless the checkpoint
    ``trained`` for these specs matches ``task`` and ``sensor`` (None: not checked)."""
    problems = [
        msg
        for mine, theirs in ((trained.task, task), (trained.sensor, sensor))
        if theirs is not None
        and (msg := spec_mismatch(mine, theirs, f"checkpoint vs {what}")) is not None
    ]
    if problems:
        raise CheckpointError(
            f"{where}: trained for another task or sensor than {what}: {'; '.join(problems)}"
        )


def model_signature(state: Mapping[str, torch.Tensor]) -> str:
    """Hash of the parameter names and shapes: equal exactly when weights are interchangeable."""
    lines = sorted(f"{k}:{tuple(v.shape)}" for k, v in state.items())
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]


def describe_mismatch(expected: Mapping[str, tuple], found: Mapping[str, tuple]) -> str:
    """Which tensors are missing, extra or of another shape, a few of each named."""
    missing = sorted(set(expected) - set(found))
    extra = sorted(set(found) - set(expected))
    shapes = sorted(k for k in set(expected) & set(found) if expected[k] != found[k])
    parts = []
    for label, keys, fmt in (
        ("missing from the checkpoint", missing, lambda k: k),
        ("not in the model", extra, lambda k: k),
        ("of another shape", shapes, lambda k: f"{k} {found[k]} vs model {expected[k]}"),
    ):
        if keys:
            listed = ", ".join(fmt(k) for k in keys[:_MAX_LISTED])
            more = f" and {len(keys) - _MAX_LISTED} more" if len(keys) > _MAX_LISTED else ""
            parts.append(f"{len(keys)} tensor(s) {label}: {listed}{more}")
    return "; ".join(parts)


def resolve_checkpoint(path: str | Path) -> Path:
    """The checkpoint folder that ``path`` (a folder or its checkpoint.json) names."""
    path = Path(path)
    if path.name == META and path.is_file():
        return path.parent
    if (path / META).is_file():
        return path
    old = path.parent / f".old-{path.name}"
    if not path.exists() and (old / META).is_file():
        log.warning("%s is missing; using %s left by an interrupted save", path, old)
        return old
    if (path / "checkpoints").is_dir():
        raise CheckpointError(
            f"{path} is a run folder, not a checkpoint; pass {path / 'checkpoints' / 'best'} "
            f"or {path / 'checkpoints' / 'last'}"
        )
    if path.is_dir():
        raise CheckpointError(f"{path}: missing {META}; not a checkpoint (or an incomplete one)")
    raise CheckpointError(f"checkpoint {path} does not exist")


def migrate_v1(raw: dict[str, Any], where: str | Path = META) -> dict[str, Any]:
    """A format-version-1 ``checkpoint.json`` as version 2 (a new dict; see the module doc).

    The v1 model fields become the task and sensor specs; the beam directions must be those of
    the default ``SensorSpec``, since v1 did not record the beam layout itself.
    """
    out = json.loads(json.dumps(raw))
    model = out["config"]["model"]
    specs: dict[str, dict[str, Any]] = {"task": {}, "sensor": {}}
    for key, (spec, name) in V1_MODEL_FIELDS.items():
        if key in model:
            specs[spec][name] = model.pop(key)
    task = TaskSpec.from_dict(specs["task"], where=f"{where} (v1 model config)")
    sensor = SensorSpec.from_dict(specs["sensor"], where=f"{where} (v1 model config)")
    dataset = out["dataset"]
    geo = dataset.pop("lidar_geometry")
    saved = LidarGeometry(np.asarray(geo["elevations"]), np.asarray(geo["azimuths"]))
    if not saved.same_as(sensor.geometry()):
        raise CheckpointError(
            f"{where}: a version-1 checkpoint whose lidar beams ({saved.shape[0]} x "
            f"{saved.shape[1]}) are not the default SensorSpec's {sensor.shape}; add "
            "dataset.task and dataset.sensor to it by hand and set format_version 2"
        )
    dataset["task"], dataset["sensor"] = to_dict(task), to_dict(sensor)
    out["format_version"] = 2
    return out


def _verify_file(path: Path, rec: Mapping[str, Any]) -> None:
    if not path.is_file():
        raise CheckpointError(f"{path}: missing (listed in {META})")
    size = path.stat().st_size
    if size != rec["bytes"]:
        raise CheckpointError(
            f"{path}: {size} bytes, {META} records {rec['bytes']}; the file is truncated or "
            "was replaced"
        )
    if sha256_file(path) != rec["sha256"]:
        raise CheckpointError(f"{path}: checksum mismatch; the file is corrupt or was altered")


# safetensors dtype names a model's floating-point weights may be stored in (loading casts),
# and those of its integer buffers, which must match exactly.
FLOAT_DTYPES = frozenset({"F16", "BF16", "F32", "F64"})
_INT_NAMES = {
    torch.int64: "I64",
    torch.int32: "I32",
    torch.int16: "I16",
    torch.int8: "I8",
    torch.uint8: "U8",
    torch.bool: "BOOL",
}
MAX_HEADER_BYTES = 16 * 1024 * 1024  # a safetensors header (JSON) of many thousand tensors
MAX_PARAMETERS = 250_000_000  # 1 GB of float32; the released sizes have 30 million


def read_header(path: Path) -> dict[str, tuple[str, tuple[int, ...]]]:
    """Name -> (safetensors dtype, shape) of every tensor in a safetensors file, from its JSON
    header alone (no tensor read); CheckpointError names the file when the header is damaged."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            n = int.from_bytes(head, "little") if len(head) == 8 else -1
            if not 2 <= n <= min(MAX_HEADER_BYTES, path.stat().st_size - 8):
                raise CheckpointError(
                    f"{path}: not a readable safetensors file (header of {n:,} bytes; at most "
                    f"{MAX_HEADER_BYTES:,} and the file's size)"
                )
            raw = f.read(n)
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read ({e.strerror or e})") from e
    header = safe_load.loads_json(raw, f"{path} (safetensors header)", CheckpointError)
    if not isinstance(header, dict):
        raise CheckpointError(f"{path}: not a readable safetensors file (header not an object)")
    out = {}
    for name, rec in header.items():
        if name == "__metadata__":
            continue
        shape = rec.get("shape") if isinstance(rec, dict) else None
        dtype = rec.get("dtype") if isinstance(rec, dict) else None
        if not (
            isinstance(dtype, str)
            and isinstance(shape, list)
            and all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in shape)
        ):
            raise CheckpointError(f"{path}: tensor {name!r} has no valid dtype and shape")
        out[name] = (dtype, tuple(shape))
    return out


def check_header(
    path: Path, expected: Mapping[str, tuple[tuple[int, ...], torch.dtype]]
) -> dict[str, tuple[str, tuple[int, ...]]]:
    """The header of weights file ``path`` after checking it against ``expected`` (name ->
    (shape, dtype) of the model's state dict): CheckpointError naming the missing, unexpected,
    wrongly shaped and wrongly typed tensors (a float tensor stored as int32, say)."""
    header = read_header(path)
    found = {k: shape for k, (_, shape) in header.items()}
    want = {k: tuple(shape) for k, (shape, _) in expected.items()}
    if want != found:
        raise CheckpointError(
            f"{path}: weights of another model ({describe_mismatch(want, found)})"
        )
    wrong = [f"{k} {dtype}" for k, (dtype, _) in header.items() if not _fits(dtype, expected[k][1])]
    if wrong:
        listed = ", ".join(sorted(wrong)[:_MAX_LISTED])
        more = f" and {len(wrong) - _MAX_LISTED} more" if len(wrong) > _MAX_LISTED else ""
        raise CheckpointError(
            f"{path}: {len(wrong)} tensor(s) of the wrong type (weights are floating point): "
            f"{listed}{more}"
        )
    return header


def _fits(stored: str, want: torch.dtype) -> bool:
    """Whether a tensor stored as safetensors dtype ``stored`` may fill a ``want`` tensor:
    any floating type for a float (loading casts), the same type otherwise."""
    if want.is_floating_point:
        return stored in FLOAT_DTYPES
    return stored == _INT_NAMES.get(want)


def require_finite(tensors: Mapping[str, torch.Tensor], path: Path) -> None:
    """CheckpointError naming the tensors of ``path`` that hold NaN or infinite values (one
    vectorised test per tensor)."""
    bad = {}
    for k, t in tensors.items():
        if t.is_floating_point():
            n = int((~torch.isfinite(t)).sum())
            if n:
                bad[k] = n
    if bad:
        names = sorted(bad)
        listed = ", ".join(f"{k} ({bad[k]:,} values)" for k in names[:_MAX_LISTED])
        more = f" and {len(names) - _MAX_LISTED} more" if len(names) > _MAX_LISTED else ""
        raise CheckpointError(
            f"{path}: {len(names)} tensor(s) hold NaN or infinite weights: {listed}{more}; the "
            "checkpoint is damaged (training diverged, or the file was altered)"
        )


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file; CheckpointError names the file when it cannot."""
    if not path.is_file():
        raise CheckpointError(f"{path}: missing")
    try:
        return load_file(path)
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: not a readable safetensors file: {e}") from e


def read_model_meta(path: str | Path, verify: bool = True) -> ModelMeta:
    """Parse and check ``checkpoint.json`` (v1 migrated); with ``verify``, also check every
    listed file's size and checksum."""
    folder = resolve_checkpoint(path)
    meta_path = folder / META
    raw = safe_load.load_json(meta_path, CheckpointError)
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CheckpointError(f"{meta_path}: not an mtgnav checkpoint (format is not {FORMAT!r})")
    version = raw.get("format_version")
    if version not in READABLE_VERSIONS:
        raise CheckpointError(
            f"{meta_path}: checkpoint format version {version!r}; this mtgnav "
            f"({mtgnav.__version__}) reads versions {list(READABLE_VERSIONS)}"
        )
    try:
        if version == 1:
            raw = migrate_v1(raw, meta_path)
        files = raw["files"]
        if verify:
            for name, rec in files.items():
                _verify_file(folder / name, rec)
        config = raw["config"]
        return ModelMeta(
            path=folder,
            variant=str(config["variant"]),
            model=from_dict(ModelConfig, config["model"], where=f"{meta_path} config.model"),
            dataset=DatasetInfo.from_json(raw["dataset"], where=f"{meta_path} dataset"),
            step=int(raw["step"]),
            epoch=int(raw["epoch"]),
            metrics=dict(raw.get("metrics", {})),
            model_signature=str(raw["model_signature"]),
            mtgnav_version=str(raw.get("mtgnav_version", "?")),
            format_version=int(version),
            state=dict(raw.get("state", {})),
            raw=raw,
        )
    except KeyError as e:
        raise CheckpointError(f"{meta_path}: missing entry {e}") from e
    except (ConfigError, TypeError, ValueError, AttributeError) as e:
        raise CheckpointError(f"{meta_path}: {e}") from e


def expected_tensors(model: nn.Module) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
    """Name -> (shape, dtype) of ``model``'s state dict (works on the meta device too)."""
    return {k: (tuple(v.shape), v.dtype) for k, v in model.state_dict().items()}


def load_weights_into(model: nn.Module, folder: Path) -> None:
    """Load ``folder``'s weights into ``model``, refusing those of another architecture (names,
    shapes and dtypes checked on the file's header before any tensor is read) and non-finite
    ones."""
    weights_path = folder / WEIGHTS
    if not weights_path.is_file():
        raise CheckpointError(f"{weights_path}: missing")
    check_header(weights_path, expected_tensors(model))
    weights = read_tensors(weights_path)
    require_finite(weights, weights_path)
    model.load_state_dict(weights, strict=True)


def _model_on_meta(meta: ModelMeta) -> MTGModel:
    """The model of ``meta`` built on the meta device: shapes, no memory; CheckpointError when
    it cannot be built or has more than MAX_PARAMETERS parameters."""
    try:
        with torch.device("meta"):
            model = make_model(meta.model, meta.sensor, meta.task, meta.grid)
    except (ConfigError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{meta.path / META}: cannot rebuild the model: {e}") from e
    n = sum(p.numel() for p in model.parameters())
    if n > MAX_PARAMETERS:
        raise CheckpointError(
            f"{meta.path / META}: the model it describes has {n:,} parameters, more than the "
            f"bound {MAX_PARAMETERS:,}"
        )
    return model


def load_model(path: str | Path, device: str | torch.device = "cpu") -> tuple[MTGModel, ModelMeta]:
    """Rebuild the model of a checkpoint from its JSON alone and load its verified weights.

    Returns ``(model in eval mode on device, ModelMeta)``; ``meta.task``, ``meta.sensor`` and
    ``meta.grid`` are what it was trained for.
    """
    meta = read_model_meta(path)
    shapes = _model_on_meta(meta)
    rebuilt = model_signature(shapes.state_dict())
    weights_path = meta.path / WEIGHTS
    if rebuilt != meta.model_signature:
        expected = {k: shape for k, (shape, _) in expected_tensors(shapes).items()}
        found = {k: shape for k, (_, shape) in read_header(weights_path).items()}
        raise CheckpointError(
            f"{weights_path}: the model built from {META} (signature {rebuilt}) differs "
            f"from the saved one ({meta.model_signature}): "
            f"{describe_mismatch(expected, found) or 'unknown'}"
        )
    check_header(weights_path, expected_tensors(shapes))
    model = make_model(meta.model, meta.sensor, meta.task, meta.grid)
    load_weights_into(model, meta.path)
    return model.to(device).eval(), meta
