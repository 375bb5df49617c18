"""``meii-model couple --out``: the output folder has a build's guarantees (lock, nothing
replaced that the tool did not check, --force only over its own coupling, recovery)."""

from __future__ import annotations

import fcntl
import json
import os
import shutil

import pytest
from click.testing import CliRunner

from meii_model.commands.coupling.couple import REPORT_NAME, couple
from meii_model.errors import InputError
from meii_model.files import output_folder
from meii_model_cli.main import cli
from tests.hostile.conftest import DEAD_PID, snapshot


@pytest.fixture(scope="module")
def coupling(tmp_path_factory):
    """One coupling of the embedded arm (right), copied by each case."""
    return couple(None, "right", out=tmp_path_factory.mktemp("couple") / "c").out_dir


def _run(*args: str):
    result = CliRunner().invoke(cli, ["couple", "--side", "right", *args])
    assert "Traceback" not in result.output + result.stderr
    return result


def _one_line_error(result, *words: str) -> None:
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: ")
    assert all(word in lines[0] for word in words), lines[0]


@pytest.mark.parametrize("case", ["user files", "foreign report", "listed-but-extra",
                                  "report of another tool", "report as folder"])
def test_force_replaces_only_its_own_coupling(tmp_path, coupling, case):
    out = tmp_path / "out"
    if case == "user files":
        out.mkdir()
        (out / "thesis.tex").write_text("precious\n")
        words = ("not a meii-model coupling",)
    elif case == "foreign report":
        out.mkdir()
        (out / REPORT_NAME).write_text('{"files": []}')
        (out / "notes.txt").write_text("mine\n")
        words = ("not a meii-model coupling",)
    elif case == "listed-but-extra":
        shutil.copytree(coupling, out)
        (out / "exo" / "mine.txt").write_text("mine\n")
        (out / "analysis").mkdir()
        words = ("exo/mine.txt", "analysis/", "not replacing it")
    elif case == "report of another tool":
        shutil.copytree(coupling, out)
        report = json.loads((out / REPORT_NAME).read_text())
        (out / REPORT_NAME).write_text(json.dumps({**report, "tool": "someone else"}))
        words = ("not a meii-model coupling",)
    else:
        out.mkdir()
        (out / REPORT_NAME).mkdir()
        words = ("not a meii-model coupling",)
    before = snapshot(tmp_path)
    _one_line_error(_run("--out", str(out), "--force"), *words)
    assert snapshot(tmp_path) == before


def test_an_existing_coupling_needs_force(tmp_path, coupling):
    out = tmp_path / "out"
    shutil.copytree(coupling, out)
    before = snapshot(tmp_path)
    _one_line_error(_run("--out", str(out)), "already exists", "--force")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("kind", ["symlink", "file"])
def test_a_target_that_is_not_a_folder_is_refused(tmp_path, kind):
    (tmp_path / "elsewhere").mkdir()
    out = tmp_path / "out"
    if kind == "symlink":
        out.symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    else:
        out.write_text("a user's file\n")
    before = snapshot(tmp_path)
    _one_line_error(_run("--out", str(out), "--force"), "not a folder")
    assert snapshot(tmp_path) == before


def test_a_second_couple_into_the_same_folder_is_refused_while_one_runs(tmp_path):
    out = tmp_path / "out"
    lock = tmp_path / ".out.meii-lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another run holds it
        _one_line_error(_run("--out", str(out)), "another meii-model coupling")
    finally:
        os.close(fd)
    assert not out.exists()


def test_what_a_killed_run_left_is_repaired_by_the_next(tmp_path, coupling):
    out = tmp_path / "out"
    backup = tmp_path / f".out.meii-old-{DEAD_PID}"  # killed between the two final renames
    shutil.copytree(coupling, backup)
    work = tmp_path / f".out.meii-tmp-{DEAD_PID}-x"  # killed while writing
    work.mkdir()
    (work / output_folder.WORK_MARKER).write_text(f"{DEAD_PID}\n")
    (work / "subject.toml").write_text("half\n")
    expected = snapshot(backup)
    _one_line_error(_run("--out", str(out)), "already exists")  # restored, then not replaced
    assert snapshot(out) == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_force_over_its_own_coupling_and_a_folder_appearing_meanwhile(tmp_path, coupling,
                                                                      monkeypatch):  # fmt: skip
    out = tmp_path / "out"
    shutil.copytree(coupling, out)
    (out / "exo" / "validation.json").write_text("{}")  # what validate adds to the exo
    result = couple(None, "right", out=out, force=True)
    assert sorted(result.report["files"]) == result.report["files"]
    assert not (out / "exo" / "validation.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]

    other = tmp_path / "other"

    def appear(step: str) -> None:
        written = any((work / REPORT_NAME).is_file() for work in tmp_path.glob(".other.*"))
        if step == "unmarked" and written:  # the coupling's own move (not its exo build's)
            other.mkdir()
            (other / "theirs.txt").write_text("made meanwhile")

    monkeypatch.setattr(output_folder, "checkpoint_hook", appear)
    with pytest.raises(InputError, match="appeared while building"):
        couple(None, "right", out=other)
    assert sorted(p.name for p in other.iterdir()) == ["theirs.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other", "out"]
