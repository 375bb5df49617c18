"""Recorded sessions to OpenSim motion files (``meii-model motion``).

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

The solver batches the frames itself (chunks, threads, and for the forward solve the
continuation from the level wrist and the warm start along the recording). A bad row
(unparseable, NaN, time not increasing, a pose out of reach, a rail outside its travel, a
coordinate outside its range) stops the conversion with its row and line numbers, or is
dropped with ``skip_bad``. Decisions: ``docs/motion.md``.

Text I/O is what dominates a long recording, so both directions are vectorized: the CSV is
parsed by numpy's C reader, and :func:`format_rows` writes numbers by table look-up of
four-digit groups (fixed point, 1e-12 resolution), not one ``%`` per number.

The modules: :mod:`.model_info` (the build's coordinates), :mod:`.recording` (the CSV),
:mod:`.solve` (every frame, its checks and the reasons of bad rows), :mod:`.mot_format`
(the .mot file and the number formatter), :mod:`.conversion` (all of it).

May import every stage (``errors`` .. ``validate``); only ``commands`` import it.
"""

from __future__ import annotations

from meii_model.commands.motion.conversion import Conversion, convert
from meii_model.commands.motion.model_info import ModelInfo, load_model_info, model_info
from meii_model.commands.motion.mot_format import Progress, format_rows, mot_header, write_mot
from meii_model.commands.motion.recording import (
    ANATOMICAL,
    ELBOW_INDEX,
    ENCODERS,
    FOREARM_INDEX,
    QUANTITIES,
    SOURCES,
    TIME_COLUMNS,
    Recording,
    detect_columns,
    read_recording,
)
from meii_model.commands.motion.solve import (
    GIVEN,
    RANGE_TOLERANCE,
    REPORT_ROWS,
    SERIAL_SLICE,
    BadRow,
    Motion,
    Problem,
    solve_motion,
)

__all__ = [
    "ANATOMICAL", "ELBOW_INDEX", "ENCODERS", "FOREARM_INDEX", "GIVEN", "QUANTITIES",
    "RANGE_TOLERANCE", "REPORT_ROWS", "SERIAL_SLICE", "SOURCES", "TIME_COLUMNS", "BadRow",
    "Conversion", "ModelInfo", "Motion", "Problem", "Progress", "Recording",
    "convert", "detect_columns", "format_rows", "load_model_info", "model_info", "mot_header",
    "read_recording", "solve_motion", "write_mot",
]  # fmt: skip
