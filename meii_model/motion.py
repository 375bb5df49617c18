"""Recorded sessions to OpenSim motion files (``meii-model motion``, GitHub issue 9).

A recording is a CSV file with a ``time`` column (s) and either what the robot's encoders
measure (``elbow``, ``forearm``, rails ``l1``-``l3``) or the anatomical coordinates (``elbow``,
``forearm``, wrist ``alpha``, ``beta`` and ring position ``xc``); every column name carries
its unit (``_rad``, ``_deg``, ``_m``). :func:`convert` turns it into a ``.mot`` file with one
column per coordinate of the model, q1..q18, in SI units (rad and m, ``inDegrees=no``):

- passive coordinates (Table 6: q1-q5, q7, q18) at the model's defaults (the subject's
  settings), from the build folder's ``manifest.json`` (:func:`load_model_info`);
- actuated q6, q8 from the input; the rails q12-q14 from the input (encoders) or from the
  closed-form inverse solve (anatomical);
- dependent q9-q11, q15-q17 from the RPS solution of every frame (Section 2.2:
  ``solve_rps`` with ``("l1", "l2", "l3")`` given, forward, or ``("alpha", "beta", "xc")``,
  inverse), mapped by ``serial_from_rps`` (Section 2.3).

The solve is vectorized over chunks of frames; the forward solve is warm-started along the
recording (a frame the level-wrist start cannot solve is re-solved from its neighbour's
solution, across chunk boundaries too). A bad row (unparseable, NaN, time not increasing, a
pose out of reach, a rail outside its travel, a coordinate outside its range) stops the
conversion with its row and line numbers, or is dropped with ``skip_bad``. Decisions:
``docs/motion.md``.

Text I/O is what dominates a long recording, so both directions are vectorized: the CSV is
parsed by numpy's C reader, and :func:`format_rows` writes numbers by table look-up of
four-digit groups (fixed point, 1e-12 resolution), not one ``%`` per number.
"""

from __future__ import annotations

import enum
import functools
import math
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meii_model import __version__
from meii_model.errors import InputError
from meii_model.kinematics.rps import FORWARD, INVERSE, Status, solve_rps
from meii_model.kinematics.serial import COORDINATES, PRISMATIC
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import DEFAULT, Params
from meii_model.writers._format import ZERO_SNAP
from meii_model.writers.manifest import MANIFEST_NAME

ENCODERS, ANATOMICAL = "encoders", "anatomical"
SOURCES = (ENCODERS, ANATOMICAL)

TIME_COLUMNS = ("time", "time_s")
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
LENGTH_UNITS = {"m": 1.0}

#: The quantities each source needs, in the order of :attr:`Recording.values`.
QUANTITIES: dict[str, tuple[str, ...]] = {
    ENCODERS: ("elbow", "forearm", "l1", "l2", "l3"),
    ANATOMICAL: ("elbow", "forearm", "alpha", "beta", "xc"),
}
_UNITS = {"elbow": ANGLE_UNITS, "forearm": ANGLE_UNITS, "alpha": ANGLE_UNITS,
          "beta": ANGLE_UNITS, "l1": LENGTH_UNITS, "l2": LENGTH_UNITS, "l3": LENGTH_UNITS,
          "xc": LENGTH_UNITS}  # fmt: skip
#: The RPS variables (Eq. 4) each source gives the solver, from values[:, 2:5].
GIVEN = {ENCODERS: FORWARD, ANATOMICAL: INVERSE}

#: Indices (q_k - 1) the motion fills: q6, q8 from the input, q9-q17 from the RPS solution.
ELBOW_INDEX, FOREARM_INDEX = 5, 7
SERIAL_SLICE = slice(8, 17)
#: Frames per solver call: small enough to stay in the CPU cache (one call on 600k frames is
#: 2-3x slower) and below the solver's own threading threshold (rps.PARALLEL_MIN_POSES), so
#: that the chunks themselves run in parallel, serial_from_rps included. The warm start
#: carries across chunks (_retry_from_neighbours).
CHUNK = 16384
WORKERS = min(os.cpu_count() or 1, 4)
#: A coordinate this far outside its range (rad or m) is out of range: round-off only.
RANGE_TOLERANCE = 1e-12
#: Statuses of the forward solve that a start from a neighbouring frame may cure.
RETRYABLE = (Status.NO_CONVERGENCE, Status.SINGULAR, Status.OTHER_MODE)
#: How many bad rows a report lists one by one.
REPORT_ROWS = 5

Progress = Callable[[str, int, int], None]  # (stage, frames done, frames in all)


# --------------------------------------------------------------------------------------
# The model: what the manifest of a build folder says about its coordinates.


@dataclass(frozen=True)
class CoordinateInfo:
    """One coordinate of the built model (Table 6), SI units."""

    q: int
    name: str  # the model's (OpenSim's) name: a column of the .mot file
    kind: str  # "revolute" or "prismatic"
    role: str  # "passive", "actuated" or "dependent"
    lower: float
    upper: float
    default: float

    @property
    def unit(self) -> str:
        return "m" if self.kind == PRISMATIC else "rad"


@dataclass(frozen=True)
class ModelInfo:
    """The coordinates q1..q18 of a built model, and where they came from."""

    coordinates: tuple[CoordinateInfo, ...]
    arm: str | None = None
    robot_name: str | None = None
    source: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def defaults(self) -> np.ndarray:
        return np.array([c.default for c in self.coordinates])

    @property
    def lower(self) -> np.ndarray:
        return np.array([c.lower for c in self.coordinates])

    @property
    def upper(self) -> np.ndarray:
        return np.array([c.upper for c in self.coordinates])


def model_info(model) -> ModelInfo:
    """The :class:`ModelInfo` of a :class:`~meii_model.model.RobotModel` (no files needed)."""
    coords = tuple(
        CoordinateInfo(c.q, c.name, c.kind, c.role, c.lower, c.upper, c.default)
        for c in model.coordinates
    )
    return _checked(ModelInfo(coords, model.arm, model.robot_name, "model"))


def load_model_info(path: str | Path) -> ModelInfo:
    """The coordinates of a build folder (or of its ``manifest.json`` given directly), read
    with :func:`meii_model.writers.manifest.read_manifest`."""
    from meii_model.writers.manifest import read_manifest

    path = Path(path)
    folder = path.parent if path.name == MANIFEST_NAME and path.is_file() else path
    try:
        data = read_manifest(folder)
    except InputError as exc:
        raise InputError(f"--model {exc}") from None
    manifest = folder / MANIFEST_NAME
    entries = data["coordinates"]
    if not isinstance(entries, list):
        raise InputError(f"--model {manifest}: 'coordinates' is not a list (q1..q18 expected)")
    coords = tuple(sorted((_coordinate_entry(e, manifest) for e in entries), key=lambda c: c.q))
    return _checked(ModelInfo(coords, data["arm"], data.get("robot_name"), str(manifest)))


def _coordinate_entry(entry, manifest: Path) -> CoordinateInfo:
    q = entry.get("q", "?") if isinstance(entry, dict) else "?"
    where = f"--model {manifest}: coordinate q{q}"
    try:
        lower, upper = (float(v) for v in entry["range"])
        return CoordinateInfo(
            q=int(entry["q"]), name=str(entry["osim_coordinate"]), kind=str(entry["type"]),
            role=str(entry["role"]), lower=lower, upper=upper, default=float(entry["default"]),
        )  # fmt: skip
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{where}: {exc!r} (each needs q, osim_coordinate, type, range [lo, hi], default, "
            "role)"
        ) from None


def _checked(info: ModelInfo) -> ModelInfo:
    """The motion fills coordinates by the paper's indices: the model must agree (Table 6)."""
    where = f"--model {info.source}" if info.source != "model" else "model"
    qs = [c.q for c in info.coordinates]
    if qs != list(range(1, 19)):
        raise InputError(f"{where}: coordinates q = {qs}; expected q1..q18 once each")
    for coord, paper in zip(info.coordinates, COORDINATES, strict=True):
        if (coord.kind, coord.role) != (paper.kind, paper.role):
            raise InputError(
                f"{where}: q{coord.q} {coord.name} is {coord.role} {coord.kind}; "
                f"Table 6 has q{paper.q} {paper.role} {paper.kind}"
            )
        values = (coord.lower, coord.upper, coord.default)
        if not all(map(math.isfinite, values)) or not coord.lower <= coord.default <= coord.upper:
            raise InputError(
                f"{where}: q{coord.q} {coord.name}: range [{coord.lower}, {coord.upper}] and "
                f"default {coord.default} must be finite with lower <= default <= upper"
            )
    if len(set(info.names)) != 18:
        raise InputError(f"{where}: coordinate names repeat: {', '.join(info.names)}")
    return info


# --------------------------------------------------------------------------------------
# Reading a recording.


@dataclass(frozen=True, eq=False)
class Recording:
    """A parsed CSV recording, SI units.

    ``values`` (N, 5) holds :data:`QUANTITIES` ``[source]`` in that order; ``lines`` (N,) the
    CSV line number of every data row; ``problems`` maps a row index (0-based) whose text
    could not be read to the reason (its values are NaN).
    """

    path: Path
    source: str
    columns: tuple[str, ...]  # the input columns used, in the order of time + values
    time: np.ndarray
    values: np.ndarray
    lines: np.ndarray
    problems: dict[int, str] = field(default_factory=dict)
    ignored: tuple[str, ...] = ()

    def __len__(self) -> int:
        return self.time.shape[0]


def _allowed_text() -> str:
    def names(quantities):
        return ", ".join(f"{q}_{'|'.join(_UNITS[q])}" for q in quantities)

    return (
        f"time (s) and either encoders: {names(QUANTITIES[ENCODERS])} "
        f"or anatomical: {names(QUANTITIES[ANATOMICAL])}"
    )


def _find_column(header: list[str], quantity: str, where: str) -> str | None:
    found = [f"{quantity}_{unit}" for unit in _UNITS[quantity] if f"{quantity}_{unit}" in header]
    if len(found) > 1:
        raise InputError(f"{where}: columns {' and '.join(found)} both give {quantity}; keep one")
    return found[0] if found else None


def detect_columns(header: list[str], source: str | None, where: str) -> tuple[str, list[str]]:
    """The source and the columns (time first, then :data:`QUANTITIES`) a header gives."""
    if source is not None and source not in SOURCES:
        raise InputError(f"--from {source!r}: allowed values are {', '.join(SOURCES)}")
    found = f"found columns: {', '.join(header) if any(header) else '(none)'}"
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise InputError(f"{where}: column {', '.join(duplicates)} given twice; {found}")
    times = [t for t in TIME_COLUMNS if t in header]
    if len(times) != 1:
        problem = "no time column" if not times else "two time columns"
        raise InputError(f"{where}: {problem}; {found}; allowed: {_allowed_text()}")
    complete = {}
    for name in SOURCES:
        columns = [_find_column(header, q, where) for q in QUANTITIES[name]]
        if all(columns):
            complete[name] = columns
    if source is None:
        if len(complete) != 1:
            problem = "both column sets (give --from)" if complete else "no complete column set"
            raise InputError(f"{where}: {problem}; {found}; allowed: {_allowed_text()}")
        source = next(iter(complete))
    elif source not in complete:
        raise InputError(
            f"{where}: --from {source} needs {', '.join(f'{q}_<unit>' for q in QUANTITIES[source])}"
            f"; {found}; allowed: {_allowed_text()}"
        )
    return source, [times[0], *complete[source]]


def read_recording(path: str | Path, source: str | None = None) -> Recording:
    """Parse a recording CSV (see the module docstring); ``source`` None: from the header.

    Lines starting with ``#`` and blank lines before the header are skipped; blank lines
    after it too (their line numbers are kept). Columns that neither set uses are ignored
    (:attr:`Recording.ignored`).
    """
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    header_line, header, start = _split_header(raw, where)
    source, columns = detect_columns(header, source, where)
    end = len(raw)
    while end > start and raw[end - 1 : end].isspace():  # trailing blank lines are not rows
        end -= 1
    if end <= start:
        raise InputError(f"{where}: no data rows after the header (line {header_line})")
    data = _read_fast(path, raw, start, end, header_line, len(header))
    if data is not None:
        line_numbers = np.arange(header_line + 1, header_line + 1 + data.shape[0])
        problems: dict[int, str] = {}
    else:
        lines = _decode(raw[start:end], where).split("\n")
        keep = np.array([bool(line.strip()) for line in lines], dtype=bool)
        line_numbers = np.arange(header_line + 1, header_line + 1 + len(lines))[keep]
        lines = [line for line, k in zip(lines, keep, strict=True) if k]  # blank: no row
        data, problems = _parse_rows(lines, header, columns)
    factors = [_UNITS[q][c.rpartition("_")[2]] for q, c in zip(QUANTITIES[source], columns[1:],
                                                                strict=True)]  # fmt: skip
    used = [header.index(c) for c in columns]
    values = data[:, used[1:]] * np.array(factors)
    ignored = tuple(h for h in header if h not in columns)
    return Recording(path, source, tuple(columns), np.ascontiguousarray(data[:, used[0]]),
                     values, line_numbers, problems, ignored)  # fmt: skip


def _decode(data: bytes, where: str) -> str:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where}: not a UTF-8 text file ({exc})") from None
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def _split_header(raw: bytes, where: str) -> tuple[int, list[str], int]:
    """(line number of the header, its column names, the offset of the data after it).
    Only the lines up to the header are decoded: the data goes to numpy as it is."""
    pos, line_no = 3 if raw.startswith(b"\xef\xbb\xbf") else 0, 0  # a UTF-8 byte-order mark
    while pos < len(raw):
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line_no += 1
        line = _decode(raw[pos:end], where).strip()
        pos = end + 1
        if line and not line.startswith("#"):
            return line_no, [h.strip().strip('"').strip() for h in line.split(",")], pos
    raise InputError(f"{where}: empty file: no header; allowed: {_allowed_text()}")


def _read_fast(path: Path, raw: bytes, start: int, end: int, skip: int, width: int):
    """The data rows by numpy's C reader straight from the file, or None when the file is
    not a plain table (a bad value, a row of another length, not UTF-8, a blank line: numpy
    skips those, so the rows would not match the lines): then the line-by-line reader says
    which row and why."""
    rows = raw.count(b"\n", start, end) + 1
    try:
        data = np.loadtxt(path, delimiter=",", comments=None, dtype=float, ndmin=2,
                          skiprows=skip, encoding="utf-8")  # fmt: skip
    except (ValueError, UnicodeDecodeError):
        return None
    return data if data.shape == (rows, width) else None


def _parse_rows(lines: list[str], header: list[str], columns: list[str]):
    """(N, len(header)) floats and {row: problem}, line by line: which row and why (the
    row's values become NaN)."""
    used = {header.index(c): c for c in columns}
    data = np.full((len(lines), len(header)), np.nan)
    problems: dict[int, str] = {}
    for row, line in enumerate(lines):
        fields = line.split(",")
        if len(fields) != len(header):
            problems[row] = f"{len(fields)} values; the header has {len(header)} columns"
            continue
        for index, name in used.items():
            try:
                data[row, index] = float(fields[index])
            except ValueError:
                problems[row] = f"{name} = {fields[index].strip()!r} is not a number"
                data[row] = np.nan
                break
    return data, problems


# --------------------------------------------------------------------------------------
# Solving every frame.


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
    qp = np.empty((n, 12))
    status = np.empty(n, dtype=np.int8)
    q = np.empty((n, 18))
    q[:] = info.defaults
    q[:, ELBOW_INDEX] = values[:, 0]
    q[:, FOREARM_INDEX] = values[:, 1]

    def solve_chunk(start: int) -> int:
        stop = min(n, start + CHUNK)
        with np.errstate(invalid="ignore"):  # NaN rows: flagged by their status
            sol = solve_rps(values[start:stop, 2:5], given, params=params)
            qp[start:stop], status[start:stop] = sol.q, sol.status
            q[start:stop, SERIAL_SLICE] = serial_from_rps(sol.q, params)
        return stop

    # numpy releases the GIL in its kernels: chunks solve in parallel, in order of the file.
    with ThreadPoolExecutor(WORKERS) as pool:
        for stop in pool.map(solve_chunk, range(0, n, CHUNK)):
            if progress is not None:
                progress("solving", stop, n)
    if recording.source == ENCODERS:
        retried = _retry_from_neighbours(values[:, 2:5], qp, status, params)
        if retried.size:
            q[retried, SERIAL_SLICE] = serial_from_rps(qp[retried], params)
    problem = _problems(recording, info, q, status)
    return Motion(recording, info, q, problem, status)


def _retry_from_neighbours(lengths, qp, status, params: Params) -> np.ndarray:
    """Re-solve frames the default start missed from the solution of the frame before them,
    then (backwards) of the frame after them: a warm start along the recording, across chunk
    boundaries. Only frames next to a solved one are tried, so a run of unreachable frames
    costs one attempt per pass. Returns the indices of the frames it solved."""
    retry = np.isin(status, RETRYABLE)
    if not retry.any():
        return np.zeros(0, dtype=np.intp)
    n = len(status)
    candidates = np.flatnonzero(retry)
    for step, order in ((-1, candidates), (1, candidates[::-1])):
        for i in order:
            j = i + step
            if not 0 <= j < n or status[j] != Status.OK or status[i] == Status.OK:
                continue
            sol = solve_rps(lengths[i : i + 1], FORWARD, guess=qp[j : j + 1], params=params)
            if sol.status[0] == Status.OK:
                qp[i], status[i] = sol.q[0], Status.OK
    return candidates[status[candidates] == Status.OK]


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
        f"{name} = {_in_unit(name, v)}"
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


def _in_unit(column: str, si_value: float) -> str:
    """An SI value shown in the unit of its input column."""
    unit = column.rpartition("_")[2]
    value = si_value / ANGLE_UNITS[unit] if unit in ANGLE_UNITS else si_value
    return f"{value:.12g} {unit}"


# --------------------------------------------------------------------------------------
# Writing numbers fast: fixed point by table look-up of four-digit groups.


def _words(strings) -> np.ndarray:
    """ASCII strings of at most 4 characters as uint32 words, NUL-padded (NUL = no byte)."""
    return np.array([s.encode("ascii") for s in strings], dtype="S4").view(np.uint32)


GROUP = 10000  # four decimal digits per word
#: A four-digit group g as a word: index g "0042"; g + GROUP with trailing zeros dropped
#: ("4200" -> "42", 0 -> nothing): the last written group of the decimals.
_DIGITS = np.concatenate([_words(f"{i:04d}" for i in range(GROUP)),
                          _words(f"{i:04d}".rstrip("0") for i in range(GROUP))])  # fmt: skip
#: The most significant group with leading zeros dropped: index g "42"; g + GROUP: nothing
#: (a zero group before the first digit).
_LEADING = np.concatenate([_words(f"{i:d}".rjust(4, "\0") for i in range(GROUP)),
                           np.zeros(GROUP, np.uint32)])  # fmt: skip
_NEWLINE = _words(["\n"])[0]
_POINT = _words(["."])[0]
DECIMALS = 12  # 1e-12 s, rad, m resolution; three four-digit groups
_EXACT = 2.0**53  # integers below this are exact in a double: the digit arithmetic is exact
BLOCK = 8192  # rows formatted at a time: the table (~2 MB) stays in cache (measured fastest)


@functools.cache
def _heads(delimiter: str) -> np.ndarray:
    """delimiter + sign + units digit + point: 40 words, index neg*20 + point*10 + digit."""
    return _words(
        f"{delimiter}{'-' if neg else ''}{digit}{'.' if point else ''}"
        for neg in (0, 1) for point in (0, 1) for digit in range(10)
    )  # fmt: skip


@dataclass(frozen=True)
class _Column:
    """How one column is written: ``constant`` bytes, or fixed point with ``decimals``
    and ``int_words`` four-digit groups before the point (0: the compact head word, for
    |x| < 9.5: delimiter, sign, units digit and point in one word)."""

    delimiter: str
    constant: bytes | None = None
    decimals: int = DECIMALS
    int_words: int = 0

    @property
    def width(self) -> int:
        """Words per row."""
        if self.constant is not None:
            return len(self.constant) // 4
        if self.int_words == 0:
            return 1 + self.decimals // 4
        return 1 + self.int_words + (1 + self.decimals // 4 if self.decimals else 0)


def _exact_positional(value: float) -> str:
    """The shortest digits that round-trip ``value``, without an exponent ("0.00001");
    round-off below ``ZERO_SNAP`` as 0, like ``writers.fmt``."""
    if abs(value) < ZERO_SNAP:
        return "0"
    return np.format_float_positional(value, unique=True, trim="-")


def _plan(column: np.ndarray, delimiter: str) -> _Column:
    if column.size == 0:
        return _Column(delimiter, constant=b"")
    lowest, highest = float(column.min()), float(column.max())  # NaN propagates
    if not (math.isfinite(lowest) and math.isfinite(highest)):
        raise ValueError("format_rows: NaN or infinite value")
    if lowest == highest:  # e.g. a passive coordinate: exact, written once
        text = (delimiter + _exact_positional(lowest)).encode("ascii")
        return _Column(delimiter, constant=text.ljust(-(-len(text) // 4) * 4, b"\0"))
    top = max(-lowest, highest)
    if top < 9.5:  # rint(x 1e12) keeps the units digit below 10
        return _Column(delimiter)
    for decimals in (12, 8, 4, 0):
        if (top + 1.0) * 10.0**decimals < _EXACT:
            digits = len(str(int(top + 1.0)))
            return _Column(delimiter, decimals=decimals, int_words=-(-digits // 4))
    raise ValueError(f"format_rows: |value| {top:g} too large for the fixed-point format")


def _split(values: np.ndarray, power: float) -> tuple[np.ndarray, np.ndarray]:
    """(values // power, values % power) for non-negative integers held as doubles, exact
    and much faster than int64 division. Exact because (values // power + 1) * power stays
    below 2**53 (``_plan`` chooses the decimals so): a remainder r >= 1 keeps the quotient
    at least 1/power above an integer, more than the division's rounding error; r = 0
    divides exactly."""
    high = np.floor(values / power)
    return high, values - high * power


def _column_into(out: np.ndarray, column: np.ndarray, plan: _Column) -> None:
    """Write one column's words into ``out`` (rows, plan.width), a view of the table."""
    if plan.constant is not None:
        out[:] = np.frombuffer(plan.constant, np.uint32)
        return
    scaled = np.rint(column * 10.0**plan.decimals)
    neg = scaled < 0  # -0.0 and values that round to 0 are written "0"
    integer, rest = _split(np.abs(scaled), 10.0**plan.decimals)
    groups = plan.decimals // 4
    zero_after = np.ones(column.shape[0], dtype=bool)  # all later groups zero: strip zeros
    for k in range(groups - 1, -1, -1):  # least significant group first
        rest, group = _split(rest, float(GROUP)) if k else (rest, rest)
        index = group.astype(np.intp)
        out[:, plan.width - groups + k] = _DIGITS.take(index + GROUP * zero_after)
        zero_after &= index == 0
    if plan.int_words == 0:
        head = neg * 20 + (~zero_after) * 10 + integer.astype(np.intp)
        out[:, 0] = _heads(plan.delimiter).take(head)
        return
    out[:, 0] = np.where(neg, *_words([plan.delimiter + "-", plan.delimiter]))
    zero_before = np.ones(column.shape[0], dtype=bool)  # all earlier groups zero
    for k in range(plan.int_words):
        digits, integer = _split(integer, float(GROUP) ** (plan.int_words - 1 - k))
        index = digits.astype(np.intp)
        if k < plan.int_words - 1:
            word = np.where(zero_before, _LEADING.take(index + GROUP * (index == 0)),
                            _DIGITS.take(index))  # fmt: skip
        else:  # the units group: at least one digit
            word = np.where(zero_before, _LEADING.take(index), _DIGITS.take(index))
        out[:, 1 + k] = word
        zero_before &= index == 0
    if plan.decimals:
        out[:, 1 + plan.int_words] = np.where(zero_after, 0, _POINT)


def format_rows(
    columns: Sequence[np.ndarray], delimiter: str = "\t", block: int = BLOCK
) -> Iterator[bytes]:
    """Text of a table, one line per row, in blocks of ``block`` rows.

    Numbers are fixed point with 12 decimals (trailing zeros dropped: 0.001, 2, -0.5) for
    |x| < 9000, so within 5e-13 of the value; larger magnitudes keep 8, 4 or 0 decimals (an
    integer below 2**53 is exact). A constant column is written exactly (the shortest digits
    that round-trip, still without exponent; round-off below 1e-15 as 0).
    Raises ValueError for NaN or infinite values.

    How: every column becomes uint32 words of four characters, looked up by four-digit group;
    NUL bytes stand for characters not written, and one ``bytes.translate`` removes them.
    """
    columns = [np.asarray(c, dtype=float) for c in columns]
    plans = [_plan(c, "" if k == 0 else delimiter) for k, c in enumerate(columns)]
    n = columns[0].shape[0] if columns else 0
    width = sum(p.width for p in plans) + 1
    for start in range(0, n, block):
        stop = min(n, start + block)
        table = np.empty((stop - start, width), np.uint32)
        offset = 0
        for column, plan in zip(columns, plans, strict=True):
            _column_into(table[:, offset : offset + plan.width], column[start:stop], plan)
            offset += plan.width
        table[:, offset] = _NEWLINE
        yield table.tobytes().translate(None, b"\0")


# --------------------------------------------------------------------------------------
# The motion file.


def mot_header(name: str, rows: int, columns: int, metadata: dict[str, str]) -> str:
    """The header of an OpenSim motion file: readable by ``Storage`` (name, version, nRows,
    nColumns, ``endheader``) and by ``TimeSeriesTable`` (key=value pairs)."""
    lines = [name, "version=1", f"nRows={rows}", f"nColumns={columns}", "inDegrees=no"]
    for key, value in metadata.items():
        if "\n" in value or "=" in key:
            raise ValueError(f"mot_header: metadata {key!r} = {value!r} must be one line")
        lines.append(f"{key}={value}")
    lines.append("endheader")
    return "\n".join(lines) + "\n"


def write_mot(
    path: str | Path, time: np.ndarray, q: np.ndarray, names: Sequence[str],
    metadata: dict[str, str] | None = None, progress: Progress | None = None,
) -> Path:  # fmt: skip
    """Write ``time`` (N,) and the coordinates ``q`` (N, len(names)) as a .mot file, in SI
    units (``inDegrees=no``), tab separated. Written to a temporary name and renamed: no
    half-written file under ``path``."""
    path = Path(path)
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    header = mot_header(path.stem, n, len(names) + 1, metadata or {})
    header += "\t".join(["time", *names]) + "\n"
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(header.encode("utf-8"))
            columns = [time, *(q[:, k] for k in range(q.shape[1]))]
            for block, text in enumerate(format_rows(columns)):
                fh.write(text)
                if progress is not None:
                    progress("writing", min(n, (block + 1) * BLOCK), n)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------------------
# The whole conversion.


def _check_output(path: Path) -> None:
    """Refuse an output that cannot be written before any work is done."""
    if path.is_dir():
        raise InputError(f"-o {path}: is a folder; give the .mot file to write")
    if not path.parent.is_dir():
        raise InputError(f"-o {path}: the folder {path.parent} does not exist")


@dataclass(frozen=True, eq=False)
class Conversion:
    """What :func:`convert` did: the file, the frames written and the rows left out."""

    path: Path
    motion: Motion
    frames: int

    @property
    def skipped(self) -> int:
        return self.motion.bad_count


def convert(
    csv_path: str | Path, model: str | Path | ModelInfo, out_path: str | Path,
    source: str | None = None, skip_bad: bool = False, params: Params = DEFAULT,
    progress: Progress | None = None,
) -> Conversion:  # fmt: skip
    """Convert a recording CSV into an OpenSim .mot file for the model of a build folder.

    A bad row raises InputError naming its row, line and reason, unless ``skip_bad``: then
    it is left out (see :attr:`Conversion.motion` ``.bad_rows()``).
    """
    _check_output(Path(out_path))
    info = model if isinstance(model, ModelInfo) else load_model_info(model)
    recording = read_recording(csv_path, source)
    motion = solve_motion(recording, info, params, progress)
    bad = motion.bad_count
    if bad and not skip_bad:
        first = motion.bad_rows(1)[0]
        more = f"; {bad} bad rows in all" if bad > 1 else ""
        raise InputError(f"{csv_path}: {first}{more} (--skip-bad leaves bad rows out)")
    ok = motion.ok
    frames = int(np.count_nonzero(ok))
    if frames == 0:
        raise InputError(f"{csv_path}: every row is bad; first: {motion.bad_rows(1)[0]}")
    metadata = {
        "model": info.robot_name or "unknown",
        "arm": info.arm or "unknown",
        "source": recording.source,
        "input": Path(csv_path).name,
        "skipped_rows": str(bad),
        "units": "SI: time in s, revolute coordinates in rad, prismatic coordinates in m",
        "generator": f"meii-model {__version__} motion",
    }
    time, q = (recording.time, motion.q) if not bad else (recording.time[ok], motion.q[ok])
    path = write_mot(out_path, time, q, info.names, metadata, progress)
    return Conversion(path, motion, frames)


__all__ = [
    "ANATOMICAL", "ENCODERS", "SOURCES", "BadRow", "Conversion", "CoordinateInfo", "ModelInfo",
    "Motion", "Problem", "Recording", "convert", "detect_columns", "format_rows",
    "load_model_info", "model_info", "mot_header", "read_recording", "solve_motion",
    "write_mot",
]  # fmt: skip
