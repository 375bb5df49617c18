"""Reading a recording: a CSV file with a ``time`` column and the encoder or the anatomical
coordinates, every column name ending in its unit (header parsing and units:
:mod:`meii_model.files.csv_input`)."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meii_model.errors import InputError, printable, shown
from meii_model.files import csv_input
from meii_model.kinematics.rps import VARIABLE_UNITS
from meii_model.kinematics.serial import COORDINATES

ENCODERS, ANATOMICAL = "encoders", "anatomical"
SOURCES = (ENCODERS, ANATOMICAL)

TIME_COLUMNS = ("time", "time_s")

#: The quantities each source needs, in the order of :attr:`Recording.values`.
QUANTITIES: dict[str, tuple[str, ...]] = {
    ENCODERS: ("elbow", "forearm", "l1", "l2", "l3"),
    ANATOMICAL: ("elbow", "forearm", "alpha", "beta", "xc"),
}
#: Indices (q_k - 1) of the joints both sources give directly: q6 and q8 (Table 6).
ELBOW_INDEX, FOREARM_INDEX = 5, 7
#: SI unit of every quantity: elbow and forearm are q6 and q8, the others RPS variables.
UNITS: dict[str, str] = {
    "elbow": COORDINATES[ELBOW_INDEX].unit,
    "forearm": COORDINATES[FOREARM_INDEX].unit,
    **{name: VARIABLE_UNITS[name] for name in ("l1", "l2", "l3", "alpha", "beta", "xc")},
}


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
        return ", ".join(f"{q}_{'|'.join(csv_input.SUFFIXES[UNITS[q]])}" for q in quantities)

    return (
        f"time (s) and either encoders: {names(QUANTITIES[ENCODERS])} "
        f"or anatomical: {names(QUANTITIES[ANATOMICAL])}"
    )


def _find_column(header: list[str], quantity: str, where: str) -> str | None:
    found = [c for c in csv_input.column_names(quantity, UNITS[quantity]) if c in header]
    if len(found) > 1:
        raise InputError(f"{where}: columns {' and '.join(found)} both give {quantity}; keep one")
    return found[0] if found else None


def detect_columns(header: list[str], source: str | None, where: str) -> tuple[str, list[str]]:
    """The source and the columns (time first, then :data:`QUANTITIES`) a header gives."""
    if source is not None and source not in SOURCES:
        raise InputError(f"--from {source!r}: allowed values are {', '.join(SOURCES)}")
    found = f"found columns: {printable(', '.join(header))[:200] if any(header) else '(none)'}"
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise InputError(f"{where}: column {shown(', '.join(duplicates))} given twice; {found}")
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
    """Parse a recording CSV; ``source`` None: from the header.

    Lines starting with ``#`` and blank lines before the header are skipped; blank lines
    after it too (their line numbers are kept). Columns that neither set uses are ignored
    (:attr:`Recording.ignored`).
    """
    path = Path(path)
    where = str(path)
    raw = csv_input.read_bytes(path, where)
    header = csv_input.split_header(raw, where, _allowed_text())
    names, start = header.names, header.offset
    source, columns = detect_columns(names, source, where)
    end = len(raw)
    while end > start and raw[end - 1 : end].isspace():  # trailing blank lines are not rows
        end -= 1
    if end <= start:
        raise InputError(f"{where}: no data rows after the header (line {header.line})")
    data = _read_fast(path, raw, start, end, header.line, len(names))
    if data is not None:
        line_numbers = np.arange(header.line + 1, header.line + 1 + data.shape[0])
        problems: dict[int, str] = {}
    else:
        lines = csv_input.decode(raw[start:end], where).split("\n")
        keep = np.array([bool(line.strip()) for line in lines], dtype=bool)
        line_numbers = np.arange(header.line + 1, header.line + 1 + len(lines))[keep]
        lines = [line for line, k in zip(lines, keep, strict=True) if k]  # blank: no row
        data, problems = _parse_rows(lines, names, columns)
    used = [names.index(c) for c in columns]
    factors = np.array([csv_input.si_factor(c) for c in columns[1:]])
    values = data[:, used[1:]] * factors
    ignored = tuple(h for h in names if h not in columns)
    return Recording(path, source, tuple(columns), np.ascontiguousarray(data[:, used[0]]),
                     values, line_numbers, problems, ignored)  # fmt: skip


def read_recording_blocks(path: str | Path, source: str | None = None,
                          block_bytes: int = csv_input.BLOCK_BYTES):
    """A recording CSV as consecutive :class:`Recording` blocks of about ``block_bytes``
    (``-``: standard input), in bounded memory; each block's ``lines`` are the file's line
    numbers and its ``problems`` are keyed by the row within the block. Raises InputError
    for a bad header, or a file with no data rows."""
    where = str(path)
    blocks = csv_input.read_blocks(path, where, _allowed_text(), block_bytes)
    header = next(blocks)
    names = header.names
    source, columns = detect_columns(names, source, where)
    used = [names.index(c) for c in columns]
    factors = np.array([csv_input.si_factor(c) for c in columns[1:]])
    ignored = tuple(h for h in names if h not in columns)
    rows = 0
    for line, block in blocks:
        data, line_numbers, problems = _parse_block(where, block, line, names, columns)
        if not data.shape[0]:
            continue
        rows += data.shape[0]
        yield Recording(Path(path), source, tuple(columns),
                        np.ascontiguousarray(data[:, used[0]]), data[:, used[1:]] * factors,
                        line_numbers, problems, ignored)  # fmt: skip
    if rows == 0:
        raise InputError(f"{where}: no data rows after the header (line {header.line})")


def _parse_block(where: str, block: bytes, line: int, names: list[str], columns: list[str]):
    """(data, line numbers, problems) of one block of whole lines starting at ``line``."""
    end = len(block)
    while end and block[end - 1 : end].isspace():  # trailing blank lines are not rows
        end -= 1
    if end == 0:
        return np.empty((0, len(names))), np.empty(0, dtype=np.int64), {}
    body = block[:end]
    data = _read_fast(io.BytesIO(body), body, 0, end, 0, len(names))
    if data is not None:
        return data, np.arange(line, line + data.shape[0]), {}
    lines = csv_input.decode(body, where).split("\n")
    keep = np.array([bool(text.strip()) for text in lines], dtype=bool)
    line_numbers = np.arange(line, line + len(lines))[keep]
    lines = [text for text, k in zip(lines, keep, strict=True) if k]  # blank: no row
    data, problems = _parse_rows(lines, names, columns)
    return data, line_numbers, problems


def _read_fast(path: Path, raw: bytes, start: int, end: int, skip: int, width: int):
    """The data rows by numpy's C reader straight from the file, or None when the file is
    not a plain table (a bad value, a row of another length, not UTF-8, a blank line: numpy
    skips those, so the rows would not match the lines): then the line-by-line reader says
    which row and why."""
    rows = raw.count(b"\n", start, end) + 1
    try:
        data = np.loadtxt(io.BytesIO(raw), delimiter=",",
                          comments=None, dtype=float, ndmin=2, skiprows=skip,
                          encoding="utf-8")  # fmt: skip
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
            problems[row] = csv_input.wrong_width(len(fields), len(header))
            continue
        for index, name in used.items():
            try:
                data[row, index] = csv_input.parse_float(fields[index])
            except ValueError:
                problems[row] = csv_input.not_a_number(name, fields[index])
                data[row] = np.nan
                break
    return data, problems
