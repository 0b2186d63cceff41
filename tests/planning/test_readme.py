"""The README's Python planner example runs as printed."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = "<!-- planner-example:"


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    assert MARKER in text, "the README lost its planner example marker"
    after = text[text.index(MARKER) :]
    block = re.search(r"```python\n(.*?)```", after, re.S)
    assert block is not None, "no python block after the planner example marker"
    return block.group(1)


def test_readme_planner_example_is_ten_lines():
    lines = [line for line in readme_example().splitlines() if line.strip()]
    assert len(lines) <= 11  # ten lines of planning, plus the numpy import


def test_readme_planner_example_runs(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    exec(compile(readme_example(), "README.md", "exec"), {})
    out = capsys.readouterr().out
    # The indoor room: the shipped mtg ends two paths inside it, short of the walls, and
    # chooses one of them; the others meet a wall and are reported blocked.
    assert out.startswith("ok")
