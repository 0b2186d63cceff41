"""Loading a model from a checkpoint: the models layer alone, the shipped weights, the specs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mtgnav.models.checkpoint import (
    FORMAT_VERSION,
    CheckpointError,
    load_model,
    migrate_v1,
    read_model_meta,
)
from mtgnav.models.generator import SHIPPED_NAMES, load_learned, shipped_checkpoint
from mtgnav.spec import SensorSpec, TaskSpec

# Imported by `import torch` itself (torch 2.x), so only what comes beyond that counts.
_PROBE = """
import json, sys
import torch
base = set(sys.modules)
from mtgnav.models.checkpoint import load_model
from mtgnav.models.generator import shipped_checkpoint
load_model(shipped_checkpoint("mtg"))
print(json.dumps({"new": sorted(set(sys.modules) - base), "all": sorted(sys.modules)}))
"""


def test_planning_process_imports_no_training_machinery():
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, timeout=300
    )
    mods = json.loads(out.stdout.strip().splitlines()[-1])
    assert not [m for m in mods["all"] if m.startswith("mtgnav.training")]
    banned = ("torch.utils.data", "torch.utils.tensorboard", "torch.nn.parallel.distributed")
    assert not [m for m in mods["new"] if m.startswith(banned)]


@pytest.mark.parametrize("name", SHIPPED_NAMES)
def test_shipped_weights_load_with_the_specs_they_were_trained_for(name):
    model, meta = load_model(shipped_checkpoint(name))
    assert meta.format_version == FORMAT_VERSION
    assert meta.task == TaskSpec() and meta.sensor == SensorSpec()
    assert model.task == meta.task and model.sensor == meta.sensor
    assert meta.variant == name and meta.step > 0 and "coverage" in meta.metrics


RELEASE2_META = Path(__file__).parent / "data" / "release2_mtg_checkpoint.json"


def test_v1_migration_moves_the_model_copies_into_the_specs():
    raw = json.loads(RELEASE2_META.read_text())  # the format 1 metadata release 2 shipped
    assert raw["format_version"] == 1
    raw["config"]["model"]["k"] = 3
    raw["config"]["model"]["mount_height"] = 0.8
    new = migrate_v1(raw)
    assert new["format_version"] == FORMAT_VERSION
    assert "k" not in new["config"]["model"] and "mount_height" not in new["config"]["model"]
    assert new["dataset"]["task"]["k"] == 3 and new["dataset"]["sensor"]["mount_height"] == 0.8
    assert "lidar_geometry" not in new["dataset"]
    raw["dataset"]["lidar_geometry"]["elevations"] = [0.0] * 16
    with pytest.raises(CheckpointError, match="beams"):
        migrate_v1(raw)


def test_a_checkpoint_for_another_sensor_is_refused_naming_the_fields():
    other = SensorSpec(mount_height=0.9, scan_period=0.25)
    with pytest.raises(CheckpointError, match=r"mount_height 0.6 vs 0.9.*scan_period"):
        load_learned(shipped_checkpoint("mtg"), sensor=other)
    with pytest.raises(CheckpointError, match="robot_radius 0.3 vs 0.5"):
        read_model_meta(shipped_checkpoint("mtg")).require_specs(TaskSpec(robot_radius=0.5))
    assert load_learned(shipped_checkpoint("mtg"), task=TaskSpec(), sensor=SensorSpec()).name
