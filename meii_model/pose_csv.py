"""Wrist poses to and from CSV files (``meii-model solve --input/--output``).

Input header (any order, an optional ``time`` column passed through):
``alpha_deg,beta_deg,xc_m`` or ``alpha_rad,beta_rad,xc_m`` (inverse kinematics) or
``l1_m,l2_m,l3_m`` (forward kinematics). Output: the 12 variables of Eq. 4, q9..q17 of the
serial chain, and per pose the Newton iterations, the residual max|phi| (m) and the status.
Degrees appear only in input column names that say so; the output is SI. Decoding, the
header and the units are :mod:`meii_model.csv_input`'s (a byte-order mark, Windows line ends
and ``#`` comment lines before the header are accepted).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model import csv_input
from meii_model.errors import InputError
from meii_model.files import atomic_write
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


def read_poses(path: Path) -> PoseTable:
    """The poses of a CSV file; bad input names the line, the column and the value."""
    path = Path(path)
    where = f"{INPUT_OPTION} {path}"
    raw = csv_input.read_bytes(path, where)
    header = csv_input.split_header(raw, where, _allowed())
    names = header.names
    csv_input.check_duplicates(names, where)
    columns = [h for h in names if h != "time"]
    layout = next((key for key in LAYOUTS if sorted(key) == sorted(columns)), None)
    if layout is None:
        raise InputError(f"{where}: header {','.join(names)} is not one of: {_allowed()}")
    reader = csv.reader(io.StringIO(csv_input.decode(raw[header.offset :], where)))
    data = [_parse_row(where, header.line + reader.line_num, row, names)
            for row in reader if row]  # fmt: skip
    if not data:
        raise InputError(f"{where}: no data rows after the header (line {header.line})")
    table = np.array(data, dtype=float)
    values = np.stack([table[:, names.index(c)] * csv_input.si_factor(c) for c in layout],
                      axis=1)  # fmt: skip
    time = table[:, names.index("time")] if "time" in names else None
    return PoseTable(LAYOUTS[layout], values, time)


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
                f"{csv_input.at_line(where, line, name)}: {text.strip()!r} is not a number"
            ) from None
    return out


def solution_rows(sol: RPSSolution) -> tuple[list[str], list[list[str]]]:
    """Header and rows (strings) of the output CSV, exact to the last bit (repr)."""
    serial = serial_from_rps(sol.q)
    header = [*RPS_COLUMNS, *SERIAL_COLUMNS, "iterations", "residual", "status"]
    rows = []
    for i in range(len(sol)):
        numbers = [*sol.q[i], *serial[i]]
        rows.append([*(repr(float(v)) for v in numbers), str(int(sol.iterations[i])),
                     repr(float(sol.residual[i])), STATUS_NAMES[Status(int(sol.status[i]))]])
    return header, rows


def solve_file(src: Path, dst: Path) -> RPSSolution:
    """Solve every pose of ``src`` and write ``dst``; rows keep their order and time.
    ``dst`` is checked before any work and written by :func:`meii_model.files.atomic_write`
    (nothing half-written under its name; an unwritable place is an InputError)."""
    csv_input.check_output(dst, OUTPUT_OPTION, inputs=[src])
    table = read_poses(src)
    sol = solve_rps(table.values, given=table.given)
    header, rows = solution_rows(sol)
    if table.time is not None:
        header = ["time", *header]
        rows = [[repr(float(t)), *row] for t, row in zip(table.time, rows, strict=True)]
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    atomic_write(dst, text.getvalue().encode("utf-8"), OUTPUT_OPTION, inputs=[src])
    return sol
