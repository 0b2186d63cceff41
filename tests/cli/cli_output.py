"""What the CLI tests read from a command's output."""


def error_line(capsys) -> str:
    """The one error line of the last command (progress bars and info lines may precede it)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("mtgnav: error: ")]
    assert len(lines) == 1, err
    return lines[0]
