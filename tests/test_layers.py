"""The package's layers point one way: the import-linter contracts in pyproject.toml hold.

The contracts ([tool.importlinter]) list the layers top first; a module may import only from its
own layer or below, imports inside functions and under TYPE_CHECKING included. The checker is
also run on a copy of the package with a violation planted, to show that it can fail.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "mtgnav"
PYPROJECT = ROOT / "pyproject.toml"

pytest.importorskip("importlinter", reason="import-linter is in the dev extra")


def lint(src: Path) -> subprocess.CompletedProcess:
    """Run import-linter with the project's contracts on the ``mtgnav`` package under ``src``."""
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        f"sys.exit(lint_imports(config_filename={str(PYPROJECT)!r}, no_cache=True))"
    )
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=src, env=env, capture_output=True, text=True, timeout=120
    )


def copy_package(tmp_path: Path) -> Path:
    shutil.copytree(PACKAGE, tmp_path / "mtgnav", ignore=shutil.ignore_patterns("assets", "*.pyc"))
    return tmp_path


def plant(src: Path, module: str, line: str) -> None:
    path = src / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = src / module.replace(".", "/") / "__init__.py"
    path.write_text(path.read_text() + f"\n\ndef _planted():\n    {line}\n")


def layers() -> list[str]:
    contracts = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]
    return next(c for c in contracts if c["id"] == "layers")["layers"]


def test_every_top_level_module_is_a_required_layer():
    named = [m for layer in layers() for m in re.split(r"\s*[|:]\s*", layer.strip())]
    assert not [m for m in named if m.startswith("(")], "an optional layer goes quiet on a rename"
    modules = {
        f"mtgnav.{p.stem}"
        for p in PACKAGE.iterdir()
        if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").exists()
    }
    assert modules == set(named), f"not in the contracts: {sorted(modules - set(named))}; " \
        f"in the contracts but gone: {sorted(set(named) - modules)}"  # fmt: skip


def test_the_package_keeps_its_layer_order():
    result = lint(PACKAGE.parent)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize(
    "module, line, message",
    [
        # A lazy import pointing up: the lowest layers may not reach the CLI.
        ("mtgnav.world.grid", "from mtgnav.cli import main", "mtgnav.world is not allowed"),
        # Metrics sit below the generators that they score.
        ("mtgnav.metrics", "import mtgnav.generators.api", "mtgnav.metrics is not allowed to"),
        # models and data are independent of each other.
        ("mtgnav.models.losses", "import mtgnav.data.dataset", "mtgnav.models is not allowed"),
        # The planner may sit above training but must not use it.
        ("mtgnav.planning", "import mtgnav.training.loop", "mtgnav.planning is not allowed"),
        # The bottom layer is ordered: spec reads config, so config may not read spec (a cycle).
        ("mtgnav.config", "import mtgnav.spec", "mtgnav.config is not allowed to import"),
        ("mtgnav.metrics", "import mtgnav.metrics_torch", "mtgnav.metrics is not allowed to"),
        # bags is a required layer: below the planners that replay bags.
        ("mtgnav.bags.io", "import mtgnav.navigation.loop", "mtgnav.bags is not allowed to"),
    ],
)
def test_a_planted_upward_import_breaks_the_contract(tmp_path, module, line, message):
    src = copy_package(tmp_path)
    plant(src, module, line)
    result = lint(src)
    assert result.returncode != 0
    assert message in result.stdout, result.stdout + result.stderr
