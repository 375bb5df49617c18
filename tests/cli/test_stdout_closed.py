"""Standard output closed by its reader (``meii-model solve ... --output - | head -1``).

Not an error: the command stops quietly, with exit code 141 = 128 + SIGPIPE, the status a
shell reports for a Unix tool that a closed pipe stops. Each case runs the real entry point
in a forked child whose standard output is a real pipe; the parent reads one line and
closes its end, as ``head -1`` does. (A fork, not a new interpreter: the child has every
module loaded already.)
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

from meii_model_cli import main as cli_main
from tests.conftest import REPO

#: More than a pipe holds (64 KiB on Linux): the writer meets the closed end.
ROWS = 600


def _into_head(args: list[str], read_all: bool = False) -> tuple[int, bytes, bytes]:
    """Run ``meii-model ARGS | head -1`` (``| cat`` with ``read_all``): (exit status, the
    line read, or everything, and stderr)."""
    out_r, out_w = os.pipe()
    err_r, err_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: meii-model with stdout and stderr on the pipes
        code = 99
        try:
            signal.alarm(60)
            os.close(out_r)
            os.close(err_r)
            os.dup2(out_w, 1)
            os.dup2(err_w, 2)
            # As the interpreter opens them: text over a buffered writer, which writes a chunk
            # whole (a raw file's write may stop short when the reader goes).
            sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115 - the child's own stdout
            sys.stderr = open(2, "w", closefd=False, buffering=1)  # noqa: SIM115
            cli_main.main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 98
        finally:
            os._exit(code)
    os.close(out_w)
    os.close(err_w)
    with os.fdopen(out_r, "rb") as reader:
        line = reader.read() if read_all else reader.readline()  # then closed, as head -1 does
    with os.fdopen(err_r, "rb") as errors:
        stderr = errors.read()
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), line, stderr


@pytest.fixture(scope="module")
def poses(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("pipe") / "poses.csv"
    rows = [f"{(i % 21) - 10},{(i % 11) - 5},0.09" for i in range(ROWS)]
    path.write_text("alpha_deg,beta_deg,xc_m\n" + "\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """The example recording, repeated at 1 ms steps to more rows than a pipe holds."""
    lines = (REPO / "examples" / "trial_encoders.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    time = header.split(",").index("time")
    out = [header]
    for i in range(ROWS):
        fields = rows[i % len(rows)].split(",")
        fields[time] = f"{i * 0.001:.3f}"
        out.append(",".join(fields))
    path = tmp_path_factory.mktemp("pipe") / "trial.csv"
    path.write_text("\n".join(out) + "\n")
    return path


def test_solve_into_a_closed_pipe_stops_quietly(poses):
    code, line, stderr = _into_head(["solve", "--input", str(poses), "--output", "-"])
    assert line.endswith(b",status\n")  # the header row
    assert (code, stderr) == (141, b"")


def test_motion_into_a_closed_pipe_stops_quietly(recording, default_builds):
    model = default_builds["left"].out_dir
    code, line, stderr = _into_head(["motion", str(recording), "--model", str(model), "-o", "-",
                                     "--from", "encoders"])  # fmt: skip
    assert line  # the .mot's first line reached the reader
    assert (code, stderr) == (141, b"")


def test_a_reader_that_takes_everything_leaves_exit_code_0(poses):
    code, text, stderr = _into_head(["solve", "--input", str(poses), "--output", "-"],
                                    read_all=True)  # fmt: skip
    assert code == 0 and text.count(b"\n") == ROWS + 1
