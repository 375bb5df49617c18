"""SIGTERM and SIGINT stop a command as a failure does (the lock, temporary files and work
folders cleaned up, exit 128 + the signal), and a temporary file a kill -9 left is recognised
and removed by the next run.

A forked child runs the command through the CLI's entry point (which installs the signal
handling) and signals itself at a chosen moment: no timing guesses.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from tests.hostile.conftest import DEAD_PID, invoke

POSES = "alpha_deg,beta_deg,xc_m\n" + "0,0,0.1\n" * 50
RECORDING = ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n" + "".join(
    f"{t / 100:g},0,0,0.12,0.12,0.12\n" for t in range(5)))  # fmt: skip


def _run_in_child(args: list[str], arm) -> tuple[int, str]:
    """(exit status as a shell reports it, stderr) of ``meii-model ARGS`` in a forked child,
    ``arm()`` called there first (it sets up the self-signal)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: stderr into the pipe, the command, never back into pytest
        code = 99
        try:
            os.close(read)
            sys.stderr = open(write, "w", buffering=1)  # noqa: SIM115 - the child's to the end
            signal.signal(signal.SIGINT, signal.default_int_handler)
            arm()
            from meii_model_cli.main import main

            main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 98
        finally:
            os._exit(code)
    os.close(write)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            with os.fdopen(read, "rb") as fh:
                return os.waitstatus_to_exitcode(status), fh.read().decode()
        time.sleep(0.01)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    pytest.fail(f"{args} did not end")


def _signal_at_step(step: str, signum: int):
    def arm() -> None:
        from meii_model.files import output_folder

        output_folder.checkpoint_hook = lambda name: (
            os.kill(os.getpid(), signum) if name == step else None)

    return arm


def _signal_at_fsync(signum: int):
    """Signal the process when it flushes its first output file to disk: mid-write."""

    def arm() -> None:
        real = os.fsync

        def fsync(fd):
            os.kill(os.getpid(), signum)
            return real(fd)

        os.fsync = fsync

    return arm


@pytest.mark.parametrize(("signum", "code", "name"), [(signal.SIGTERM, 143, "SIGTERM"),
                                                     (signal.SIGINT, 130, "SIGINT")])
@pytest.mark.parametrize("step", ["work-created", "formats-written"])
def test_a_signalled_build_cleans_up_like_a_failure(tmp_path, monkeypatch, signum, code, name,
                                                    step):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    status, err = _run_in_child(["build", "--out", "b", "--formats", "srdf"],
                                _signal_at_step(step, signum))  # fmt: skip
    assert status == code, err
    assert err.strip().splitlines()[-1] == f"meii-model: error: interrupted by {name}"
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == []  # no b, no .b.meii-lock, no .b.meii-tmp-*


def test_a_signalled_build_over_a_build_keeps_the_old_one(tmp_path, monkeypatch, small_build):
    import shutil

    monkeypatch.chdir(tmp_path)
    shutil.copytree(small_build, tmp_path / "b")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    status, err = _run_in_child(["build", "--out", "b", "--formats", "srdf", "--force"],
                                _signal_at_step("manifest-written", signal.SIGTERM))
    assert status == 143, err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signalled_solve_leaves_no_temporary(tmp_path, monkeypatch, signum, code):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in.csv").write_text(POSES)
    status, err = _run_in_child(["solve", "--input", "in.csv", "--output", "o.csv"],
                                _signal_at_fsync(signum))  # fmt: skip
    assert status == code, err
    assert os.listdir(tmp_path) == ["in.csv"]  # no o.csv, no .o.csv.meii-tmp-*


def test_a_killed_motion_to_stdout_leaves_a_temporary_the_next_run_removes(
        tmp_path, monkeypatch, small_build):  # fmt: skip
    """kill -9 of ``motion -o -`` leaves its frame store in the temporary folder, named with
    its pid; the next run finds it (that pid is gone) and removes it."""
    import tempfile

    from meii_model.commands.motion import conversion

    store = tmp_path / "tmp"
    store.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(store))
    (tmp_path / "r.csv").write_text(RECORDING)

    def kill_after_a_block() -> None:
        real = conversion._add_block

        def add(*args, **kwargs):
            real(*args, **kwargs)
            os.kill(os.getpid(), signal.SIGKILL)

        conversion._add_block = add

    args = ["motion", str(tmp_path / "r.csv"), "--model", str(small_build), "-o", "-"]
    status, _ = _run_in_child(args, kill_after_a_block)
    assert status == -signal.SIGKILL
    left = [p.name for p in store.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".{conversion.STDOUT_STORE}.meii-tmp-")
    mine = store / f".{conversion.STDOUT_STORE}.meii-tmp-{os.getpid()}-live"
    mine.write_bytes(b"a running process's")  # a live pid's file is never touched
    result = invoke(*args)
    assert result.exit_code == 0, result.stderr
    assert [p.name for p in store.iterdir()] == [mine.name]


def test_stale_temporaries_beside_an_output_are_removed_by_the_next_write(tmp_path):
    from meii_model.files.output import atomic_write

    stale = tmp_path / f".o.csv.meii-tmp-{DEAD_PID}-abcd"
    stale.write_bytes(b"half")
    atomic_write(tmp_path / "o.csv", b"whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.csv"]
    assert Path(tmp_path / "o.csv").read_bytes() == b"whole"
