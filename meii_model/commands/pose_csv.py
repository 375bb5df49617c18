"""Wrist poses to and from CSV files (``meii-model solve --input/--output``).

Input header (any order, an optional ``time`` column passed through):
``alpha_deg,beta_deg,xc_m`` or ``alpha_rad,beta_rad,xc_m`` (inverse kinematics) or
``l1_m,l2_m,l3_m`` (forward kinematics). Output: the 12 variables of Eq. 4, q9..q17 of the
serial chain, and per pose the Newton iterations, the residual max|phi| (m) and the status.
Degrees appear only in input column names that say so; the output is SI. Decoding, the
header and the units are :mod:`meii_model.files.csv_input`'s (a byte-order mark, Windows line ends
and ``#`` comment lines before the header are accepted).
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.errors import InputError, cut, shown
from meii_model.files import csv_input
from meii_model.files.output import atomic_write
from meii_model.files.pipeline import ahead
from meii_model.kinematics.rps import (
    FORWARD,
    INVERSE,
    VARIABLE_UNITS,
    VARIABLES,
    RPSSolution,
    Status,
    solve_rps,
)
from meii_model.kinematics.serial import COORDINATES
from meii_model.kinematics.serial_map import serial_from_rps

#: Accepted input layouts: column names -> the given variables (Eq. 4) in that order.
LAYOUTS: dict[tuple[str, str, str], tuple[str, str, str]] = {
    ("alpha_deg", "beta_deg", "xc_m"): INVERSE,
    ("alpha_rad", "beta_rad", "xc_m"): INVERSE,
    ("l1_m", "l2_m", "l3_m"): FORWARD,
}
INPUT_OPTION, OUTPUT_OPTION = "--input", "--output"

RPS_COLUMNS = tuple(f"{name}_{VARIABLE_UNITS[name]}" for name in VARIABLES)
SERIAL_COLUMNS = tuple(f"q{c.q}_{c.unit}" for c in COORDINATES[8:17])  # q9_rad .. q17_rad
STATUS_NAMES = {s: s.name.lower() for s in Status}


@dataclass(frozen=True)
class PoseTable:
    """The parsed input: the given variables (SI), their names, and the time column."""

    given: tuple[str, str, str]
    values: np.ndarray  # (N, 3), SI
    time: np.ndarray | None


def _allowed() -> str:
    return "; ".join(",".join(key) for key in LAYOUTS) + " (each optionally with a time column)"


def _layout(names: list[str], where: str) -> tuple[str, str, str]:
    csv_input.check_duplicates(names, where)
    columns = [h for h in names if h != "time"]
    layout = next((key for key in LAYOUTS if sorted(key) == sorted(columns)), None)
    if layout is None:
        raise InputError(f"{where}: header {cut(','.join(names))} is not one of: "
                         f"{_allowed()}")  # fmt: skip
    return layout


def _parse_block(where: str, line: int, block: bytes, names: list[str]) -> np.ndarray:
    """(rows, columns) floats of one block of whole lines: numpy's C reader, or, when it
    refuses the block, line by line to name the line, the column and the value."""
    try:
        data = np.loadtxt(io.BytesIO(block), delimiter=",", comments=None, dtype=float,
                          ndmin=2, encoding="utf-8")  # fmt: skip
        if data.shape[1] == len(names) and data.shape[0] == block.count(b"\n") + (
                not block.endswith(b"\n")):  # fmt: skip
            return data
    except (ValueError, UnicodeDecodeError):
        pass
    reader = csv.reader(io.StringIO(csv_input.decode(block, where)))
    rows = [_parse_row(where, line + reader.line_num - 1, row, names) for row in reader if row]
    return np.array(rows, dtype=float).reshape(-1, len(names))


def _tables(path, where: str):
    """The layout, the header names and the parsed blocks of a pose CSV."""
    blocks = csv_input.read_blocks(path, where, _allowed(), csv_input.BLOCK_BYTES)
    header = next(blocks)
    names = header.names
    layout = _layout(names, where)
    yield LAYOUTS[layout], layout, names, header
    for line, block in blocks:
        data = _parse_block(where, line, block, names)
        if data.shape[0]:
            yield data


def _pose_table(layout, names, data: np.ndarray, given) -> PoseTable:
    values = np.stack([data[:, names.index(c)] * csv_input.si_factor(c) for c in layout],
                      axis=1)  # fmt: skip
    time = data[:, names.index("time")] if "time" in names else None
    return PoseTable(given, values, time)


def read_poses(path: Path) -> PoseTable:
    """The poses of a CSV file, all in memory (``solve_file`` streams them instead); bad
    input names the line, the column and the value."""
    where = f"{INPUT_OPTION} {path}"
    tables = _tables(path, where)
    given, layout, names, header = next(tables)
    blocks = list(tables)
    if not blocks:
        raise InputError(f"{where}: no data rows after the header (line {header.line})")
    return _pose_table(layout, names, np.concatenate(blocks), given)


def _parse_row(where: str, line: int, row: list[str], header: list[str]) -> list[float]:
    if len(row) != len(header):
        raise InputError(
            f"{csv_input.at_line(where, line)}: {len(row)} values, the header has {len(header)}"
        )
    out = []
    for name, text in zip(header, row, strict=True):
        try:
            out.append(csv_input.parse_float(text))
        except ValueError:
            raise InputError(
                f"{csv_input.at_line(where, line, name)}: {shown(text.strip())} is not a "
                f"number{csv_input.non_ascii_digits(text)}"
            ) from None
    return out


OUTPUT_HEADER = (*RPS_COLUMNS, *SERIAL_COLUMNS, "iterations", "residual", "status")
_STATUS_TEXT = np.array([STATUS_NAMES[s] for s in sorted(Status)], dtype=object)




#: Rows written by one :func:`_text` call: its text (about 7 MB) and its index arrays stay
#: small beside the block read (memory), and closer to the CPU's caches.
TEXT_ROWS = 16_384


def _texts(table: PoseTable, sol: RPSSolution):
    """The output text of a block, in parts of :data:`TEXT_ROWS` rows."""
    for start in range(0, len(sol), TEXT_ROWS):
        part = slice(start, start + TEXT_ROWS)
        yield _text(PoseTable(table.given, table.values[part],
                              None if table.time is None else table.time[part]),
                    RPSSolution(sol.q[part], sol.iterations[part], sol.residual[part],
                                sol.status[part]))  # fmt: skip


def _text(table: PoseTable, sol: RPSSolution) -> bytes | bytearray:
    """The output rows of one block, every float the shortest digits that read back as the
    same double (what ``%r`` writes): by orjson (Ryu, in Rust: about 20 times faster than
    ``repr``) in one call for the whole block, flattened, so that the text is the values
    joined by commas only. Every field is then found by its comma, and the fields that are
    not shortest-digit floats are overwritten in place, the unused bytes NUL and deleted in
    one ``translate``: the iterations and the status (written by orjson as a placeholder
    number as long as the longest status name), and the values orjson does not write as
    ``%r`` does (NaN, infinities, 1e-10 <= |x| < 1e-4; rare in poses), given the
    placeholder too and replaced by their ``%r``.
    :func:`_text_repr` gives the same bytes, by ``%r``, row by row."""
    try:
        import orjson
    except ImportError:  # pragma: no cover - a declared dependency
        return _text_repr(table, sol)
    n, first = len(sol), 0 if table.time is None else 1
    floats = first + sol.q.shape[1] + len(SERIAL_COLUMNS)
    width = floats + 3  # ..., iterations, residual, status
    iterations = sol.iterations.astype(np.intp)
    if n == 0 or iterations.min() < 0 or iterations.max() >= _MAX_ITERATIONS:
        return _text_repr(table, sol)
    out = np.empty((n, width))
    if first:
        out[:, 0] = table.time
    out[:, first : first + sol.q.shape[1]] = sol.q
    out[:, first + sol.q.shape[1] : floats] = serial_from_rps(sol.q)
    out[:, floats] = _PLACEHOLDER
    out[:, floats + 1] = sol.residual
    out[:, floats + 2] = _PLACEHOLDER
    flat = out.ravel()
    with np.errstate(invalid="ignore"):
        magnitude = np.abs(flat)
        low, high = _ORJSON_DIFFERS
        odd = np.flatnonzero(~(magnitude < np.inf) | ((magnitude >= low) & (magnitude < high)))
    odd_values = flat[odd].tolist()
    flat[odd] = _PLACEHOLDER
    buffer = bytearray(orjson.dumps(flat, option=orjson.OPT_SERIALIZE_NUMPY))
    text = np.frombuffer(buffer, np.uint8)
    commas = np.flatnonzero(text == _COMMA)
    if commas.size != n * width - 1:  # pragma: no cover - no number has a comma
        return _text_repr(table, sol)
    starts = np.empty(n * width, np.intp)  # where every field begins
    starts[0] = 1  # after "["
    starts[1:] = commas + 1
    text[0] = 0
    text[commas[width - 1 :: width]] = _NEWLINE  # the last field of a row ends the line
    text[-1] = _NEWLINE  # the closing "]"
    span = np.arange(_PLACEHOLDER_LENGTH)
    rows = np.arange(n) * width
    text[starts[rows + floats][:, None] + span] = _iteration_text()[iterations]
    status = sol.status.astype(np.intp)
    text[starts[rows + width - 1][:, None] + span] = _STATUS_FIELDS[status]
    if odd.size:  # NaN, infinities, and the magnitudes orjson writes otherwise than %r
        text[starts[odd][:, None] + span] = _fields(b"%r" % value for value in odd_values)
    return buffer.translate(None, b"\0")


_COMMA, _NEWLINE = ord(","), ord("\n")
#: The number written in the iterations and status columns before their text replaces it:
#: orjson's shortest digits of it are as long as the longest status name or longer.
_PLACEHOLDER = -1.2345678901234567e-300
_PLACEHOLDER_LENGTH = len(repr(_PLACEHOLDER))
#: Iteration counts written by :func:`_text`; a larger count goes through :func:`_text_repr`.
_MAX_ITERATIONS = 1000


def _fields(texts) -> np.ndarray:
    """Byte strings as rows of a (k, _PLACEHOLDER_LENGTH) uint8 table, NUL-padded."""
    return np.frombuffer(b"".join(t.ljust(_PLACEHOLDER_LENGTH, b"\0") for t in texts),
                         np.uint8).reshape(-1, _PLACEHOLDER_LENGTH)  # fmt: skip


assert max(len(name) for name in STATUS_NAMES.values()) <= _PLACEHOLDER_LENGTH
_STATUS_FIELDS = _fields(STATUS_NAMES[s].encode("ascii") for s in sorted(Status))
#: |x| where orjson's digits are not ``%r``'s: 0.00005 (``%r``: 5e-05), 5e-6 (5e-06); the
#: values there, NaN and the infinities (orjson: null) go in as the placeholder, and their
#: ``%r`` text (never longer) replaces it.
_ORJSON_DIFFERS = (1e-10, 1e-4)


@functools.cache
def _iteration_text() -> np.ndarray:
    return _fields(b"%d" % k for k in range(_MAX_ITERATIONS))


def _text_repr(table: PoseTable, sol: RPSSolution) -> bytes:
    """:func:`_text` by ``%r`` (NaN and infinity as ``nan``, ``inf``), in one formatting
    call for the whole block."""
    columns = [sol.q, serial_from_rps(sol.q), sol.iterations[:, None].astype(float),
               sol.residual[:, None]]  # fmt: skip
    if table.time is not None:
        columns.insert(0, table.time[:, None])
    numbers = np.hstack(columns)
    rows = numbers.tolist()
    for row, status in zip(rows, _STATUS_TEXT[sol.status.astype(np.intp)].tolist(), strict=True):
        row.append(status)
    floats = numbers.shape[1] - 2  # then iterations (%d), residual, status
    line = ",".join(["%r"] * floats + ["%d", "%r", "%s"]) + "\n"
    return ((line * len(rows)) % tuple(itertools.chain.from_iterable(rows))).encode("ascii")


def solution_rows(sol: RPSSolution) -> tuple[list[str], list[list[str]]]:
    """Header and rows (strings) of the output CSV, exact to the last bit (repr)."""
    text = _text(PoseTable(INVERSE, np.zeros((len(sol), 3)), None), sol).decode("ascii")
    return list(OUTPUT_HEADER), [line.split(",") for line in text.splitlines()]


@dataclass(frozen=True)
class SolveSummary:
    """What :func:`solve_file` solved: the rows, those not ok, the worst residual of the ok."""

    rows: int
    not_ok: int
    worst_residual: float


def solve_file(src: Path, dst: Path) -> SolveSummary:
    """Solve every pose of ``src`` and write ``dst``; rows keep their order and time.

    Streamed: blocks of :data:`csv_input.BLOCK_BYTES` are read, solved and written one after the
    other, so memory stays bounded for any length (``benchmarks/bench_streaming.py``).
    ``-`` is standard input or output. ``dst`` is checked before any work and written by
    :func:`meii_model.files.output.atomic_write` (nothing half-written under its name; never an
    input, a link or a device; an unwritable place is an InputError)."""
    csv_input.check_output(dst, OUTPUT_OPTION, inputs=[src])
    where = f"{INPUT_OPTION} {src}"
    tables = _tables(src, where)
    given, layout, names, header = next(tables)
    counts = {"rows": 0, "not_ok": 0, "worst": 0.0}

    def solved():
        for data in tables:
            table = _pose_table(layout, names, data, given)
            sol = solve_rps(table.values, given=table.given)
            ok = sol.status == Status.OK
            counts["rows"] += len(sol)
            counts["not_ok"] += int(np.count_nonzero(~ok))
            counts["worst"] = max(counts["worst"], float(sol.residual[ok].max(initial=0.0)))
            yield table, sol
        if counts["rows"] == 0:
            raise InputError(f"{where}: no data rows after the header (line {header.line})")

    def chunks():
        head = ["time", *OUTPUT_HEADER] if "time" in names else list(OUTPUT_HEADER)
        yield (",".join(head) + "\n").encode("ascii")
        for table, sol in ahead(solved()):  # three stages: read and solve, format, write
            yield from _texts(table, sol)

    atomic_write(dst, ahead(chunks()), OUTPUT_OPTION, inputs=[src])
    return SolveSummary(counts["rows"], counts["not_ok"], counts["worst"])
