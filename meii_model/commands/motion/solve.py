"""Solving every frame of a recording, and checking it.

The wrist is one :func:`~meii_model.kinematics.rps.solve_rps` call over the recording
(forward given the rails, or the closed-form inverse), then ``serial_from_rps``. The solver
does the batching: cache-sized chunks, threads for large batches, the continuation from the
level wrist and the warm start along the trajectory across its chunks, and it reports its
progress as the chunks finish.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from meii_model.commands.motion.model_info import ModelInfo
from meii_model.commands.motion.mot_format import Progress
from meii_model.commands.motion.recording import (
    ANATOMICAL,
    ELBOW_INDEX,
    ENCODERS,
    FOREARM_INDEX,
    Recording,
)
from meii_model.files import csv_input
from meii_model.kinematics.rps import CHUNK_POSES, FORWARD, INVERSE, Status, solve_rps
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import DEFAULT, Params

#: The RPS variables (Eq. 4) each source gives the solver, from values[:, 2:5].
GIVEN = {ENCODERS: FORWARD, ANATOMICAL: INVERSE}
#: Indices (q_k - 1) the RPS solution fills: q9-q17.
SERIAL_SLICE = slice(8, 17)
#: A coordinate this far outside its range (rad or m) is out of range: round-off only.
RANGE_TOLERANCE = 1e-12
#: Statuses of the forward solve that a start from a neighbouring frame may cure.
RETRYABLE = (Status.NO_CONVERGENCE, Status.SINGULAR, Status.OTHER_MODE)
#: How many bad rows a report lists one by one.
REPORT_ROWS = 5


class Problem(enum.IntEnum):
    """Why a row cannot go into the motion file (first applicable, in this order)."""

    NONE = 0
    UNREADABLE = 1  # the text is not a number, or the row has the wrong number of values
    NOT_FINITE = 2  # NaN or infinite
    TIME = 3  # time not later than an earlier row's
    SOLVER = 4  # the RPS solve failed (Status: out of reach, rail outside its travel, ...)
    RANGE = 5  # a coordinate outside the model's range


@dataclass(frozen=True)
class BadRow:
    """One row left out: its 1-based data row, its CSV line and the reason."""

    row: int
    line: int
    reason: str

    def __str__(self) -> str:
        return f"row {self.row} (line {self.line}): {self.reason}"


@dataclass(frozen=True, eq=False)
class Motion:
    """The coordinates of every frame, q1..q18 (N, 18) in SI units, and the rows' checks.

    ``problem`` (rows of the recording,) is a :class:`Problem` per row; ``status`` the RPS
    :class:`Status`; ``ok`` selects the frames that go into the file.
    """

    recording: Recording
    info: ModelInfo
    q: np.ndarray
    problem: np.ndarray
    status: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.problem == Problem.NONE

    @property
    def bad_count(self) -> int:
        return int(np.count_nonzero(~self.ok))

    def bad_rows(self, limit: int | None = REPORT_ROWS) -> list[BadRow]:
        """The first ``limit`` bad rows (None: all) with their reasons."""
        index = np.flatnonzero(~self.ok)
        index = index if limit is None else index[:limit]
        lines = self.recording.lines
        return [BadRow(int(i) + 1, int(lines[i]), self.reason(int(i))) for i in index]

    def reason(self, i: int) -> str:
        """Why row ``i`` (0-based) is bad, in words with its values; "ok" if it is not."""
        return _reason(self, i)


def solve_motion(
    recording: Recording, info: ModelInfo, params: Params = DEFAULT,
    progress: Progress | None = None,
) -> Motion:  # fmt: skip
    """Solve every frame of ``recording`` and check it (:class:`Problem`)."""
    n = len(recording)
    given = GIVEN[recording.source]
    values = recording.values
    q = np.empty((n, 18))
    q[:] = info.defaults
    q[:, ELBOW_INDEX] = values[:, 0]
    q[:, FOREARM_INDEX] = values[:, 1]
    def solving(done: int, total: int) -> None:  # the last report follows serial_from_rps
        if done < total:
            progress("solving", done, n)

    with np.errstate(invalid="ignore"):  # NaN rows: flagged by their status
        sol = solve_rps(values[:, 2:5], given, params=params,
                        progress=None if progress is None else solving)  # fmt: skip
        qp, status = sol.q, sol.status
        for i in range(0, n, CHUNK_POSES):  # blocks that stay in the CPU cache
            j = min(n, i + CHUNK_POSES)
            q[i:j, SERIAL_SLICE] = serial_from_rps(qp[i:j], params)
    if progress is not None:
        progress("solving", n, n)
    problem = _problems(recording, info, q, status)
    return Motion(recording, info, q, problem, status)


def _problems(recording: Recording, info: ModelInfo, q, status) -> np.ndarray:
    n = len(recording)
    problem = np.zeros(n, dtype=np.int8)
    time = recording.time
    finite = np.isfinite(time) & np.all(np.isfinite(recording.values), axis=1)
    earlier = _earlier_max(time)
    with np.errstate(invalid="ignore"):
        late_enough = ~(time <= earlier)
        outside = _outside(q, info)
    checks = (
        (Problem.RANGE, np.any(outside, axis=1)),
        (Problem.SOLVER, status != Status.OK),
        (Problem.TIME, ~late_enough),
        (Problem.NOT_FINITE, ~finite),
    )
    for code, bad in checks:  # later checks take precedence: assign in reverse order
        problem[bad] = code
    if recording.problems:
        problem[list(recording.problems)] = Problem.UNREADABLE
    return problem


def _outside(q: np.ndarray, info: ModelInfo) -> np.ndarray:
    """True for every value of q (N, 18) or (18,) outside its coordinate's range."""
    return (q < info.lower - RANGE_TOLERANCE) | (q > info.upper + RANGE_TOLERANCE)


def _earlier_max(time: np.ndarray) -> np.ndarray:
    """The latest finite time of the rows before each row (-inf for the first)."""
    finite = np.where(np.isfinite(time), time, -np.inf)
    out = np.empty_like(finite)
    out[:1] = -np.inf
    np.maximum.accumulate(finite[:-1], out=out[1:])
    return out


def _reason(motion: Motion, i: int) -> str:
    rec = motion.recording
    code = Problem(int(motion.problem[i]))
    names = rec.columns
    row_values = [rec.time[i], *rec.values[i]]
    if code == Problem.NONE:
        return "ok"
    if code == Problem.UNREADABLE:
        return rec.problems[i]
    if code == Problem.NOT_FINITE:
        bad = [f"{n} = {v}" for n, v in zip(names, row_values, strict=True) if not math.isfinite(v)]
        return f"{', '.join(bad)}: not a finite number"
    if code == Problem.TIME:
        earlier = np.where(np.isfinite(rec.time[:i]), rec.time[:i], -np.inf)
        j = int(np.argmax(earlier))
        return (f"time {rec.time[i]:.12g} s is not later than {rec.time[j]:.12g} s "
                f"of row {j + 1} (line {rec.lines[j]}): time must increase")  # fmt: skip
    if code == Problem.SOLVER:
        return _solver_reason(motion, i)
    info = motion.info
    q = motion.q[i]
    k = int(np.flatnonzero(_outside(q, info))[0])
    c = info.coordinates[k]
    return (f"{c.name} (q{c.q}) = {q[k]:.12g} {c.unit} is outside its range "
            f"{c.lower:.12g} .. {c.upper:.12g} {c.unit}")  # fmt: skip


def _solver_reason(motion: Motion, i: int) -> str:
    rec = motion.recording
    status = Status(int(motion.status[i]))
    given = ", ".join(
        f"{name} = {csv_input.in_column_unit(name, v)}"
        for name, v in zip(rec.columns[3:], rec.values[i, 2:5], strict=True)
    )
    text = f"{given}: {status.reason}"
    if status == Status.RAIL_OUT_OF_TRAVEL:
        travel = motion.info.coordinates[11]  # q12, rail 1: all three rails have its travel
        lo, hi = travel.lower, travel.upper
        rails = motion.q[i, 11:14] if rec.source == ANATOMICAL else rec.values[i, 2:5]
        shown = ", ".join(f"l{k + 1} = {v:.6g} m" for k, v in enumerate(rails) if np.isfinite(v))
        text += f" ({shown}; travel {lo:g} .. {hi:g} m)"
    elif rec.source == ENCODERS and status in RETRYABLE:
        text += " (no working-mode assembly of the wrist for these rails: out of reach?)"
    return text
