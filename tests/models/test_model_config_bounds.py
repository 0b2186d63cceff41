"""ModelConfig sizes are untrusted input (a checkpoint's JSON, a user's YAML): each is checked
against a stated bound, named with the bound, before any layer is built; the released sizes
and the presets stay within them."""

import pytest

from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.models.config import PRESETS, ModelConfig, released_sizes


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"latent_dim": 10**12, "attention_heads": 1}, "latent_dim 1,000,000,000,000 exceeds"),
        ({"gru_hidden": 10**6}, "gru_hidden 1,000,000 exceeds the bound 8,192"),
        ({"condition_hidden": [64] * 17}, r"condition_hidden \(layers\) 17 exceeds the bound 16"),
        ({"decoder_hidden": [10**7]}, "decoder_hidden 10,000,000 exceeds"),
        ({"range_convs": [[10**6, 3, 1, 1]]}, "range_convs channels 1,000,000 exceeds the bound"),
        ({"range_columns": 10**7}, "range_columns 10,000,000 exceeds the bound 36,000"),
        ({"max_voxels": 10**9}, "max_voxels 1,000,000,000 exceeds"),
        ({"bev_resolution": 1e-6}, "pillars along roi_x_range, more than the bound 4,096"),
        ({"roi_x_range": [-1e9, 10.0]}, r"roi_x_range .* exceeds the bound \+-1000 m"),
        ({"attention_heads": 1024, "latent_dim": 1024}, "attention_heads 1,024 exceeds the bound"),
    ],
)
def test_sizes_beyond_their_bound_are_refused_naming_field_and_bound(fields, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(ModelConfig, {**to_dict(PRESETS["mtg"][0]), **fields})


def test_released_sizes_and_presets_are_within_the_bounds():
    from_dict(ModelConfig, to_dict(released_sizes()))
    for model, _ in PRESETS.values():
        from_dict(ModelConfig, to_dict(model))
