"""`mtgnav plan`: point clouds in, plan.json and a bird's-eye PNG out."""

import json

import pytest

from mtgnav import cli


def test_plan_writes_json_and_png(tmp_path, wall_pcd, capsys):
    out = tmp_path / "plan"
    argv = ["plan", "--cloud", str(wall_pcd), "--cloud", str(wall_pcd), str(wall_pcd)]
    argv += ["--velocity", "0,0", "--goal", "10,8", "--generator", "library", "--out", str(out)]
    assert cli.main(argv) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["generator"] == "library" and data["goal"] == [10.0, 8.0]
    assert len(data["paths"]) == 5 and len(data["clouds"]) == 3
    assert data["status"] in ("ok", "no_clear_path")
    if data["status"] == "ok":
        assert not data["paths"][data["chosen"]]["blocked"]
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "paths clear" in capsys.readouterr().out


def test_plan_with_a_bad_cloud_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.pcd"
    bad.write_text("garbage\n")
    assert cli.main(["plan", "--cloud", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.pcd" in err


def test_plan_rejects_a_malformed_goal(tmp_path, wall_pcd, capsys):
    with pytest.raises(SystemExit):
        cli.main(["plan", "--cloud", str(wall_pcd), "--goal", "10", "--out", str(tmp_path)])
    assert "expected two numbers" in capsys.readouterr().err
