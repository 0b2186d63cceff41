"""JSON and YAML from untrusted files: a hostile file is refused in one line naming it, within
stated bounds of size, nesting, integer length and alias expansion; ordinary files (anchors,
NaN metrics, long seeds) read as before."""

import contextlib
import os
import threading

import pytest

from mtgnav import safe_load
from mtgnav.config import ConfigError, apply_overrides, read_yaml
from mtgnav.safe_load import UntrustedInputError, load_json, load_yaml, loads_json, loads_yaml


def billion_laughs() -> str:
    """Nine levels of nine aliases each: 2 kB of YAML that expand to 9^9 strings."""
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    prev = "a"
    for name in "bcdefghi":
        text += f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
        prev = name
    return text


DEEP = "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize(
    "load, text, message",
    [
        (loads_yaml, billion_laughs(), "alias bomb"),
        (loads_yaml, DEEP, "nested deeper than 64 levels"),
        (loads_json, DEEP, "nested deeper than 64 levels"),
        (loads_json, '{"a": ' * 70 + "1" + "}" * 70, "nested deeper than 64 levels"),
        (loads_json, "1" * 5000, "an integer of 5,000 digits, more than the 40 allowed"),
        (loads_yaml, "seed: " + "1" * 5000, "an integer of 5,000 digits"),
        (loads_yaml, "a: &a [*a]", "recursive YAML"),
        (loads_json, "{ not json", "not valid JSON"),
        (loads_yaml, "a: [", "not valid YAML"),
        (loads_json, b"\xff\xfe", "not UTF-8"),
    ],
)
def test_hostile_text_is_refused_naming_its_source(load, text, message):
    with pytest.raises(UntrustedInputError, match=message) as e:
        load(text, "the-file.yaml")
    assert str(e.value).startswith("the-file.yaml: ")
    assert "\n" not in str(e.value)


def test_the_callers_error_type_is_raised():
    with pytest.raises(ConfigError, match="alias bomb"):
        loads_yaml(billion_laughs(), "c.yaml", ConfigError)


def test_ordinary_files_read_as_before():
    data = loads_yaml("base: &b {x: 1}\ncopy: *b\nlr: 1e-3\nseed: 0x10\nempty:\n", "f")
    assert data == {"base": {"x": 1}, "copy": {"x": 1}, "lr": "1e-3", "seed": 16, "empty": None}
    assert loads_yaml("", "f") is None
    big_seed = 2**127
    out = loads_json(f'{{"seed": {big_seed}, "m": NaN, "x": [1.5, -2]}}', "f")
    assert out["seed"] == big_seed and out["m"] != out["m"] and out["x"] == [1.5, -2]
    assert loads_json("[" * 64 + "]" * 64, "f") is not None  # exactly the bound


def test_file_size_and_devices_are_bounded(tmp_path):
    big = tmp_path / "big.json"
    big.write_text("[" + "0," * 600 + "0]")
    with pytest.raises(UntrustedInputError, match="more than the 1,000 allowed"):
        load_json(big, max_bytes=1000)
    assert len(load_json(big)) == 601
    with pytest.raises(UntrustedInputError, match="/dev/zero: not a regular file"):
        load_yaml("/dev/zero")
    with pytest.raises(UntrustedInputError, match="cannot read"):
        load_yaml(tmp_path / "missing.yaml")


def test_a_pipe_is_read_up_to_the_bound(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)

    def write():
        with contextlib.suppress(BrokenPipeError), open(fifo, "wb") as f:
            f.write(b"a: 1\n" * 400)

    writer = threading.Thread(target=write)
    writer.start()
    try:
        with pytest.raises(UntrustedInputError, match="more than the 1,000 bytes allowed"):
            safe_load.read_bounded(fifo, max_bytes=1000)
    finally:
        writer.join(timeout=10)


def test_config_readers_use_the_bounds(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(billion_laughs())
    with pytest.raises(ConfigError, match=f"{bomb}: more than 1,000,000 values"):
        read_yaml(bomb)
    with pytest.raises(ConfigError, match="override 'a=.*an integer of 5,000 digits"):
        apply_overrides({}, ["a=" + "9" * 5000])
    assert apply_overrides({"t": {"k": 1}}, ["t.k=7"]) == {"t": {"k": 7}}
