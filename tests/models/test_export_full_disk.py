"""An ONNX export into a full disk is one OSError naming the file, and leaves no temporary."""

import pytest
import torch

from full_disk import leftovers
from mtgnav.config import from_dict, to_dict
from mtgnav.errors import user_message
from mtgnav.models import MTGModel
from mtgnav.models import export as ex
from mtgnav.models.config import PRESETS, ModelConfig, tiny_sizes
from mtgnav.spec import SensorSpec, TaskSpec


def test_an_export_into_a_full_disk_names_the_file(full_disk):
    cfg = from_dict(ModelConfig, {**to_dict(PRESETS["mtg"][0]), **tiny_sizes()})
    torch.manual_seed(0)
    model = MTGModel(cfg, SensorSpec(azimuth_resolution_deg=2.0), TaskSpec(k=4)).eval()
    with pytest.raises(OSError) as e:
        ex.export_onnx(model, full_disk / "m.onnx", name="tiny")
    assert user_message(e.value).startswith(f"{full_disk}/m.onnx: No space left on device")
    assert leftovers(full_disk) == []
