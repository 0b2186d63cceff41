import dataclasses

import pytest

from mtgnav.config import ConfigError, load_yaml, save_yaml
from mtgnav.models.config import PRESETS
from mtgnav.training.config import (
    TrainConfig,
    config_for_variant,
    load_train_config,
    train_config_from_data,
)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_variant_fills_model_and_loss_from_its_preset(name):
    cfg = config_for_variant(name)
    assert (cfg.model, cfg.loss) == PRESETS[name]
    assert cfg.variant == name


def test_yaml_round_trip_of_a_complete_config(tmp_path):
    cfg = config_for_variant(
        "dlow", epochs=7, max_minutes=12.5, grad_clip=None, model={"cond_dim": 4}
    )
    path = tmp_path / "train.yaml"
    save_yaml(cfg, path)
    assert load_yaml(TrainConfig, path) == cfg
    assert load_train_config(path) == cfg


def test_partial_yaml_starts_from_its_variant_and_overrides_win(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text("variant: dlow\nlr: 0.003\nmodel:\n  cond_dim: 7\n")
    cfg = load_train_config(path, ["model.gru_hidden=32", "loss.kl=0.5", "epochs=2"])
    model, loss = PRESETS["dlow"]
    assert cfg.model == dataclasses.replace(model, cond_dim=7, gru_hidden=32)
    assert cfg.loss == dataclasses.replace(loss, kl=0.5)
    assert (cfg.lr, cfg.epochs) == (0.003, 2)


def test_variant_override_changes_the_preset_under_the_file(tmp_path):
    path = tmp_path / "train.yaml"
    path.write_text("variant: mtg\nmodel:\n  cond_dim: 6\n")
    cfg = load_train_config(path, ["variant=cvae"])
    assert cfg.variant == "cvae"
    assert cfg.model == dataclasses.replace(PRESETS["cvae"][0], cond_dim=6)
    assert cfg.loss == PRESETS["cvae"][1]


@pytest.mark.parametrize(
    "text, overrides, words",
    [
        ("lrr: 0.1\n", [], ["lrr"]),
        ("model:\n  kk: 3\n", [], ["kk"]),
        ("", ["loss.nope=1"], ["nope"]),
        ("variant: transformer\n", [], ["transformer", "mtg1"]),
        ("batch_size: 0\n", [], ["batch_size"]),
        ("device: tpu\n", [], ["device"]),
        ("epochs: three\n", [], ["epochs"]),
    ],
)
def test_bad_keys_and_values_are_named(tmp_path, text, overrides, words):
    path = tmp_path / "train.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_train_config(path, overrides)
    for word in words:
        assert word in str(e.value)


def test_config_for_variant_rejects_unknown_fields():
    with pytest.raises(ConfigError, match="bogus"):
        config_for_variant("mtg", bogus=1)


def test_a_model_copy_of_a_spec_is_refused_naming_the_dataset_setting():
    with pytest.raises(ConfigError, match=r"model.mount_height .*sensor.mount_height"):
        train_config_from_data({"variant": "mtg"}, ["model.mount_height=0.9"])
    with pytest.raises(ConfigError, match=r"model.k .*task.k"):
        config_for_variant("mtg", model={"k": 3})


@pytest.mark.parametrize(
    "field, value, bound",
    [
        ("batch_size", 10**9, "65,536"),
        ("num_workers", 10**6, "256"),
        ("epochs", 10**12, "1,000,000"),
        ("max_steps", 10**12, "1,000,000,000"),
    ],
)
def test_counts_beyond_their_bound_are_refused_naming_the_bound(field, value, bound):
    with pytest.raises(
        ConfigError, match=f"TrainConfig.{field} {value:,} exceeds the bound {bound}"
    ):
        config_for_variant("mtg", **{field: value})
