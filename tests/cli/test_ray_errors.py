"""``mtgnav data synth|build --executor ray``: what goes wrong before Ray runs is one line."""

from __future__ import annotations

import socket
import sys

import pytest
from cli_output import error_line

from mtgnav.cli import main


def test_executor_ray_without_ray_installed_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    argv = ["data", "synth", "--worlds", "1", "--out", str(tmp_path / "ds"), "--executor", "ray"]
    assert main(argv) == 2
    line = error_line(capsys)
    assert "--executor ray needs Ray" in line and "pip install 'mtgnav[ray]'" in line
    assert not (tmp_path / "ds").exists()


def test_an_address_without_executor_ray_is_refused(tmp_path, capsys):
    argv = ["data", "synth", "--worlds", "1", "--out", str(tmp_path / "ds"), "--address", "h:6379"]
    assert main(argv) == 2
    assert "--address h:6379: a Ray cluster's address needs --executor ray" in error_line(capsys)


def test_an_address_nobody_listens_on_fails_in_seconds(tmp_path, capsys):
    pytest.importorskip("ray")
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "ds"
    argv = ["data", "synth", "--worlds", "1", "--out", str(out), "--executor", "ray"]
    assert main([*argv, "--address", f"127.0.0.1:{port}"]) == 2
    line = error_line(capsys)
    assert f"--address 127.0.0.1:{port}: cannot reach a Ray cluster" in line
    assert "ray start --head" in line and not (out / "manifest.json").exists()
