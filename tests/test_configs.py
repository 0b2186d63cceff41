"""Every config dataclass checks itself in ``__post_init__`` and refuses bad values with the
project's own ``ConfigError``, naming the field (``Class.field ...``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from mtgnav.config import ConfigError
from mtgnav.generators.peers import RandomConfig
from mtgnav.planning.replay import ReplayConfig
from mtgnav.spec import SensorSpec

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "mtgnav"


def config_classes():
    """(path, ClassDef) of every dataclass named *Config, *Settings, *Spec or Topics."""
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.ClassDef)
                and any(ast.unparse(d).startswith("dataclass") for d in node.decorator_list)
                and (node.name.endswith(("Config", "Settings", "Spec")) or node.name == "Topics")
            ):
                yield path, node


def problems(node: ast.ClassDef) -> list[str]:
    """What the class's ``__post_init__`` gets wrong (empty: nothing)."""
    fields = [a.target.id for a in node.body if isinstance(a, ast.AnnAssign)]
    post = [f for f in node.body if isinstance(f, ast.FunctionDef) and f.name == "__post_init__"]
    if not post:
        return [] if not fields else ["no __post_init__"]
    out = []
    for r in ast.walk(post[0]):
        if not isinstance(r, ast.Raise) or r.exc is None:
            continue
        call = r.exc if isinstance(r.exc, ast.Call) else None
        exc = ast.unparse(call.func if call else r.exc)
        text = ast.unparse(call.args[0]) if call and call.args else ""
        by_loop = any(v in text for v in ("{name}", "{f.name}", f"{node.name}.{{"))  # over fields
        named = by_loop or any(f in text for f in fields) or ".__name__}" in text
        if exc != "ConfigError" or not named:
            out.append(f"line {r.lineno}: raise {exc}({text[:60]})")
    return out


def test_every_config_raises_config_error_naming_the_field():
    found = {node.name: problems(node) for _, node in config_classes()}
    assert len(found) > 30  # the walk finds the configs
    wrong = {name: p for name, p in found.items() if p}
    assert not wrong, wrong


def test_the_checker_catches_a_bare_value_error():
    node = ast.parse(
        "@dataclass\nclass XConfig:\n    a: int = 0\n    def __post_init__(self):\n"
        "        raise ValueError(f'a must be >= 0, got {self.a}')\n"
    ).body[0]
    assert problems(node) == ["line 5: raise ValueError(f'a must be >= 0, got {self.a}')"]


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: RandomConfig(seed=-1), "RandomConfig.seed must be an integer >= 0"),
        (lambda: RandomConfig(seed=1.5), "RandomConfig.seed must be an integer >= 0"),
        (
            lambda: SensorSpec(elevation_min_deg=10.0, elevation_max_deg=-10.0),
            "SensorSpec.elevation_min_deg and elevation_max_deg",
        ),  # fmt: skip
        (lambda: ReplayConfig(path_topic="/velodyne_points"), "ReplayConfig.path_topic"),
    ],
)
def test_bad_values_are_refused_by_field_name(make, message):
    with pytest.raises(ConfigError, match=message):
        make()
