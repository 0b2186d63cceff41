"""Comma-pair options take negative numbers (a goal behind, a reversing robot): argparse would
read ``-10,0`` as an option; ``--goal -10,0`` and ``--goal=-10,0`` both work (issue 16)."""

import json

import pytest

from mtgnav.cli import build_parser, main
from mtgnav.cli.options import join_negative_values, value_options


@pytest.mark.parametrize("spelling", [["--goal", "-10,0"], ["--goal=-10,0"]])
def test_plan_takes_a_goal_behind(spelling, wall_pcd, tmp_path):
    out = tmp_path / "p"
    argv = ["plan", "--cloud", str(wall_pcd), "--generator", "straight", "--out", str(out)]
    assert main([*argv, *spelling, "--velocity", "-0.5,-1e-1"]) == 0
    saved = json.loads((out / "plan.json").read_text())
    assert saved["goal"] == [-10.0, 0.0] and saved["velocity"] == [-0.5, -0.1]


def test_every_comma_option_reads_negative_numbers():
    parser = build_parser()
    options = value_options(parser)
    assert options == {"--goal", "--velocity", "--start", "--goal-map", "--goal-latlon", "--origin"}
    argv = ["navigate", "--world", "3", "--start", "-5,2.5,-1.57", "--goal", "-1e1,-2"]
    args = parser.parse_args(join_negative_values([*argv, "--planner", "straight"], options))
    assert args.start == (-5.0, 2.5, -1.57) and args.goal == (-10.0, -2.0)
    bag = ["bag", "plan", "b.bag", "--cloud-topic", "/c", "--goal", "-3,4", "--out", "o.bag"]
    assert parser.parse_args(join_negative_values(bag, options)).goal == (-3.0, 4.0)
    south = ["navigate", "--world", "3", "--planner", "mtg", "--origin", "-33.9,18.4"]
    south += ["--goal-latlon", "-33.91,18.41"]
    args = parser.parse_args(join_negative_values(south, options))
    assert args.origin == "-33.9,18.4" and args.goal_latlon == (-33.91, 18.41)


def test_only_values_after_a_comma_option_are_joined():
    options = {"--goal"}
    assert join_negative_values(["--set", "-1,2"], options) == ["--set", "-1,2"]
    assert join_negative_values(["--goal", "-x,2"], options) == ["--goal", "-x,2"]
    assert join_negative_values(["--goal", "-1,2", "-3"], options) == ["--goal=-1,2", "-3"]


def test_the_help_says_how(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    assert "--goal -10,0 or --goal=-10,0" in " ".join(capsys.readouterr().out.split())
