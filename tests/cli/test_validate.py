"""``meii-model validate DIR``: the table, validation.json, exit codes."""

from __future__ import annotations

import json

from click.testing import CliRunner

from meii_model.build import build
from meii_model_cli.main import cli


def test_a_clean_build_exits_0_with_the_table(tmp_path):
    out = build("left", out=tmp_path / "left").out_dir
    result = CliRunner().invoke(cli, ["validate", str(out), "--samples", "3", "--seed", "7"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["check", "worst", "error", "tolerance", "result"]
    assert any(line.startswith("mirror: left files") and line.endswith("pass") for line in lines)
    assert "PASSED" in result.stdout and "FAIL" not in result.stdout
    data = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert data["samples"] == 3 and data["seed"] == 7 and data["arm"] == "left"


def test_json_option_and_no_build(tmp_path):
    out = build("right", out=tmp_path / "right").out_dir
    target = tmp_path / "report.json"
    result = CliRunner().invoke(
        cli, ["validate", str(out), "--samples", "2", "--json", str(target), "--no-progress"]
    )
    assert result.exit_code == 0 and target.is_file()
    assert not (out / "validation.json").exists()
    missing = CliRunner().invoke(cli, ["validate", str(tmp_path / "nothing")])
    assert missing.exit_code == 2 and "not found" in missing.stderr


def test_samples_must_be_positive(tmp_path):
    result = CliRunner().invoke(cli, ["validate", str(tmp_path), "--samples", "0"])
    assert result.exit_code == 2 and "--samples" in result.stderr


def test_help_gives_units():
    result = CliRunner().invoke(cli, ["validate", "--help"])
    assert result.exit_code == 0
    for word in ("deg", "(m)", "rad", "--seed", "validation.json"):
        assert word in result.output


def test_a_missing_engine_fails_naming_it_and_its_extra(tmp_path):
    """With OpenSim and Pinocchio unimportable, their checks cannot run: each is a failed row
    naming the engine, the file it did not check and the extra that installs it; exit 1."""
    import sys

    import pytest

    from meii_model.engines import opensim_engine

    out = build("right", out=tmp_path / "right").out_dir
    cached = opensim_engine._OPENSIM
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(sys.modules, "opensim", None)  # import now raises ImportError
        mp.setitem(sys.modules, "pinocchio", None)
        mp.setattr(opensim_engine, "_OPENSIM", None)  # the engine's cached module too
        result = CliRunner().invoke(cli, ["validate", str(out), "--samples", "2"])
    assert result.exit_code == 1, result.output
    rows = [line for line in result.stdout.splitlines() if line.endswith("FAIL")]
    assert [r.split("  ")[0] for r in rows] == [
        "engine opensim: not installed (pip install 'meii-model[opensim]')",
        "engine pinocchio: not installed (pip install 'meii-model[engines]')",
    ]
    assert "PASSED" not in result.stdout
    summary = ("engines not installed: opensim (pip install 'meii-model[opensim]'), "
               "pinocchio (pip install 'meii-model[engines]')")  # fmt: skip
    assert "FAILED: 2 of " in result.stdout and summary in result.stdout
    assert summary in result.stderr  # the one-line error says it too
    assert "meii_exo.osim: not checked in opensim" in result.stdout
    assert "meii_exo.urdf: not checked in pinocchio" in result.stdout
    data = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert data["passed"] is False
    assert data["missing_engines"] == {
        "opensim": "pip install 'meii-model[opensim]'",
        "pinocchio": "pip install 'meii-model[engines]'",
    }
    assert not any("osim/opensim" in c["name"] or "pinocchio ~" in c["name"]
                   for c in data["checks"] if c["group"] == "poses")  # fmt: skip
    # Nothing leaks: the engines are back, and the same build passes.
    assert opensim_engine._OPENSIM is cached
    assert all(sys.modules.get(name, sys) is not None for name in ("opensim", "pinocchio"))
    again = CliRunner().invoke(cli, ["validate", str(out), "--samples", "2"])
    assert again.exit_code == 0, again.output
    assert "not installed" not in again.stdout


def _stderr_on_a_terminal(args: list[str]) -> tuple[int, str, str]:
    """Run ``meii-model`` in a fresh process with stderr on a pseudo-terminal (as in a
    console) and stdout on a pipe: (exit code, stdout, what the terminal received)."""
    import os
    import pty
    import subprocess
    import sys

    master, slave = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "meii_model_cli.main", *args],
        stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(slave)
    received = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the process closed the terminal
            break
        if not chunk:
            break
        received += chunk
    stdout = process.stdout.read().decode()
    process.stdout.close()
    os.close(master)
    return process.wait(timeout=120), stdout, received.decode(errors="replace")


def test_progress_draws_a_bar_on_a_terminal_and_no_progress_none(tmp_path):
    import pytest

    pytest.importorskip("termios")  # pseudo-terminals: POSIX only
    out = build("right", out=tmp_path / "right").out_dir
    code, stdout, terminal = _stderr_on_a_terminal(["validate", str(out), "--samples", "2"])
    assert code == 0 and "PASSED" in stdout, stdout + terminal
    assert "validating  [" in terminal and "#" in terminal and "check mirror" in terminal
    assert "validating" not in stdout  # the bar is on stderr only
    code, stdout, terminal = _stderr_on_a_terminal(
        ["validate", str(out), "--samples", "2", "--no-progress"]
    )
    assert code == 0 and "PASSED" in stdout, stdout + terminal
    assert "validating" not in terminal and "#" not in terminal
