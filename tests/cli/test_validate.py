"""``meii-model validate DIR``: the table, validation.json, exit codes."""

from __future__ import annotations

import json
import shutil

from click.testing import CliRunner

from meii_model_cli.main import cli


def _copy(default_builds, arm: str, tmp_path):
    """A copy of the session's build (validate writes validation.json into the folder)."""
    return shutil.copytree(default_builds[arm].out_dir, tmp_path / arm)


def test_a_clean_build_exits_0_with_the_table(default_builds, tmp_path):
    out = _copy(default_builds, "left", tmp_path)
    result = CliRunner().invoke(cli, ["validate", str(out), "--samples", "3", "--seed", "7"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["check", "worst", "error", "tolerance", "result"]
    assert any(line.startswith("mirror: left files") and line.endswith("pass") for line in lines)
    assert "PASSED" in result.stdout and "FAIL" not in result.stdout
    data = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert data["samples"] == 3 and data["seed"] == 7 and data["arm"] == "left"


def test_json_option_and_no_build(default_builds, tmp_path):
    out = _copy(default_builds, "right", tmp_path)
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


def test_a_missing_engine_fails_naming_it_and_its_extra(default_builds, tmp_path):
    """With OpenSim and Pinocchio unimportable, their checks cannot run: each is a failed row
    naming the engine, the file it did not check and the extra that installs it; exit 1."""
    import sys

    import pytest

    from meii_model.engines import opensim_engine

    out = _copy(default_builds, "right", tmp_path)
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


def _on_a_terminal(work) -> str:
    """What a pseudo-terminal receives when ``work()`` runs with sys.stderr on it."""
    import os
    import pty
    import sys

    master, slave = pty.openpty()
    terminal = os.fdopen(slave, "w", encoding="utf-8", buffering=1)
    saved = sys.stderr
    sys.stderr = terminal
    try:
        work()
        terminal.flush()
    finally:
        sys.stderr = saved
        terminal.close()
    received = b""
    os.set_blocking(master, False)
    try:
        while chunk := os.read(master, 65536):
            received += chunk
    except (BlockingIOError, OSError):
        pass
    os.close(master)
    return received.decode(errors="replace")


def test_progress_draws_a_bar_on_a_terminal_only_and_no_progress_none(
    default_builds, tmp_path, monkeypatch
):
    """With stderr on a terminal, validation draws a bar naming each step; --no-progress (or a
    log file, or a pipe) draws none; the bar never reaches stdout."""
    import pytest

    pytest.importorskip("termios")  # pseudo-terminals: POSIX only
    from meii_model import validate

    out = _copy(default_builds, "right", tmp_path)
    report = {}
    terminal = _on_a_terminal(lambda: report.update(r=validate.validate_build(
        out, 2, progress=True, json_path=tmp_path / "a.json")))  # fmt: skip
    assert report["r"].passed
    assert "validating  [" in terminal and "#" in terminal and "check mirror" in terminal

    def no_bar():
        with validate.progress_bar(3, False) as bar:
            bar.update(1, current_item="check hashes")

    assert _on_a_terminal(no_bar) == ""
    asked = []
    monkeypatch.setattr(validate, "validate_build",
                        lambda *a, **kw: asked.append(kw["progress"]) or report["r"])  # fmt: skip
    for args in (["--no-progress"], []):
        CliRunner().invoke(cli, ["validate", str(out), *args])
    assert asked == [False, True]


def test_help_names_every_file_it_compares_and_the_drop():
    from meii_model.writers import FORMATS

    text = " ".join(CliRunner().invoke(cli, ["validate", "--help"]).output.split())
    # the formats whose poses validate compares (the SRDF: names only; ros2: not validated)
    shown = {"urdf": "URDF", "xacro": "xacro", "osim": ".osim", "mjcf": "MJCF"}
    for name, word in shown.items():
        assert name in FORMATS and word in text, name
    for word in ("M(q)", "g(q)", "passive drop", "mirror"):
        assert word in text, word
