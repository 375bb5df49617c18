"""``meii-model motion``: recorded sessions to OpenSim motion files (docs/motion.md).

What the tests hold:

- the written .mot loads in OpenSim 4.6 (TimeSeriesTable and Storage) with a column per
  coordinate, q1..q18 in the model's names, and its frames close the wrist's loops in the
  .osim model (constraint errors below 1e-9, both arms);
- encoder and anatomical recordings of the same motion give the same file (1e-9), and the
  encoder solve equals the closed-form inverse over the range of motion (hypothesis), for any
  chunking of the recording; passive columns are the build's subject settings;
- every kind of bad row stops the conversion with its row, line and reason (exit 2), and
  --skip-bad leaves exactly those rows out and lists them;
- the number formatter is exact to its stated resolution; the manifest reader accepts the
  manifest's spellings and rejects models that do not match Table 6.
"""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meii_model.commands import motion
from meii_model.errors import InputError
from meii_model.kinematics import rps
from meii_model.kinematics.rps import FORWARD, Status, solve_rps
from meii_model.kinematics.serial import COORDINATE_NAMES, COORDINATES, PASSIVE
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.robot.model import build_model
from meii_model.robot.physics import WRIST_COORDINATES, wrist_values
from meii_model.writers._format import ZERO_SNAP
from meii_model_cli.main import cli
from tests.conftest import REPO

DEG = math.pi / 180.0
#: A subject whose passive settings are not zero: the passive columns must carry them.
SUBJECT = """\
[passive]
cart_x_m = 0.12
slide_height_m = 0.25
shoulder_abduction_deg = 30.0
counterweight_m = 0.04
handle_position_m = 0.01
"""


# --------------------------------------------------------------------------------------
# Fixtures and helpers.


@pytest.fixture(scope="module")
def builds(tmp_path_factory) -> dict[str, Path]:
    """A build folder per arm (osim + manifest.json), built by ``meii_model.commands.build``."""
    from meii_model.commands import build
    root = tmp_path_factory.mktemp("builds")
    subject = root / "subject.toml"
    subject.write_text(SUBJECT, encoding="utf-8")
    return {
        arm: build.build(arm, subject_path=subject, out=root / arm, formats="osim").out_dir
        for arm in ("right", "left")
    }


def session(n: int = 400, seconds: float = 4.0) -> dict[str, np.ndarray]:
    """A smooth session over the range of motion, SI: the anatomical coordinates."""
    t = np.linspace(0.0, seconds, n, endpoint=False)
    return {
        "time": t,
        "elbow": -0.75 + 0.7 * np.sin(2 * np.pi * 0.4 * t),
        "forearm": 1.2 * np.sin(2 * np.pi * 0.3 * t + 0.5),
        "alpha": 0.35 * np.sin(2 * np.pi * 0.5 * t),
        "beta": 0.3 * np.sin(2 * np.pi * 0.7 * t + 1.0),
        "xc": 0.085 + 0.01 * np.sin(2 * np.pi * 0.2 * t),
    }


def rails_of(s: dict[str, np.ndarray]) -> np.ndarray:
    sol = solve_rps(np.stack([s["alpha"], s["beta"], s["xc"]], axis=1))
    assert np.all(sol.ok), "the test session must stay within the range of motion"
    return sol.q[:, 3:6]


def write_csv(path: Path, columns: dict[str, np.ndarray], preamble: str = "") -> Path:
    """A CSV with exact numbers (repr)."""
    names = list(columns)
    rows = zip(*(np.asarray(columns[k]).tolist() for k in names), strict=True)
    body = "".join(",".join(map(repr, row)) + "\n" for row in rows)
    path.write_text(preamble + ",".join(names) + "\n" + body, encoding="utf-8")
    return path


def anatomical_csv(path: Path, s: dict[str, np.ndarray], degrees: bool = True) -> Path:
    unit, k = ("deg", 1 / DEG) if degrees else ("rad", 1.0)
    return write_csv(path, {
        "time": s["time"], f"elbow_{unit}": s["elbow"] * k, f"forearm_{unit}": s["forearm"] * k,
        f"alpha_{unit}": s["alpha"] * k, f"beta_{unit}": s["beta"] * k, "xc_m": s["xc"],
    })  # fmt: skip


def encoder_csv(path: Path, s: dict[str, np.ndarray]) -> Path:
    rails = rails_of(s)
    return write_csv(path, {
        "time": s["time"], "elbow_rad": s["elbow"], "forearm_rad": s["forearm"],
        "l1_m": rails[:, 0], "l2_m": rails[:, 1], "l3_m": rails[:, 2],
    })  # fmt: skip


def read_mot(path: Path) -> tuple[dict[str, str], list[str], np.ndarray]:
    """(header key=value pairs, column labels, numbers) of a .mot file, parsed here."""
    lines = path.read_text(encoding="utf-8").splitlines()
    end = lines.index("endheader")
    meta = dict(line.split("=", 1) for line in lines[1:end] if "=" in line)
    labels = lines[end + 1].split("\t")
    data = np.loadtxt(lines[end + 2 :], delimiter="\t", ndmin=2)
    return meta, labels, data


def run(*args: str):
    return CliRunner().invoke(cli, [str(a) for a in args])


def recording(values: np.ndarray, source: str = motion.ENCODERS, time=None) -> motion.Recording:
    """A Recording in memory (SI values (N, 5) in the order of motion.QUANTITIES)."""
    n = values.shape[0]
    units = ("rad", "rad", "m", "m", "m") if source == motion.ENCODERS else (
        "rad", "rad", "rad", "rad", "m")  # fmt: skip
    columns = ("time", *(f"{q}_{u}" for q, u in zip(motion.QUANTITIES[source], units,
                                                    strict=True)))  # fmt: skip
    time = np.arange(n) * 1e-3 if time is None else time
    return motion.Recording(Path("memory.csv"), source, columns, time, values, np.arange(n) + 2)


# --------------------------------------------------------------------------------------
# OpenSim reads the file, and its frames close the loops of the .osim model.


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["right", "left"])
def test_mot_loads_in_opensim_and_its_frames_close_the_wrist_loops(builds, tmp_path, arm):
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine as engine_module
    osim = engine_module.opensim_module()  # no opensim.log in the working directory
    s = session()
    out = tmp_path / "trial.mot"
    result = run("motion", encoder_csv(tmp_path / "trial.csv", s), "--model", builds[arm],
                 "-o", out)  # fmt: skip
    assert result.exit_code == 0, result.output + result.stderr
    meta, labels, data = read_mot(out)
    info = motion.load_model_info(builds[arm])
    assert labels == ["time", *info.columns] and list(info.names) == list(COORDINATE_NAMES)
    assert info.columns[18:] == WRIST_COORDINATES  # the wrist body's, at the RPS variables
    np.testing.assert_allclose(data[:, 19:], wrist_values(data[:, 1:19]), atol=1e-9, rtol=0)
    assert meta["inDegrees"] == "no" and meta["arm"] == arm and meta["source"] == "encoders"

    table = osim.TimeSeriesTable(str(out))
    assert list(table.getColumnLabels()) == list(info.columns)
    assert table.getNumRows() == len(s["time"])
    np.testing.assert_allclose(np.array(table.getIndependentColumn()), s["time"], atol=1e-12)
    assert table.getTableMetaDataAsString("inDegrees") == "no"
    rows = np.array([table.getRowAtIndex(i).to_numpy() for i in range(table.getNumRows())])
    np.testing.assert_allclose(rows, data[:, 1:], atol=0, rtol=0)

    storage = osim.Storage(str(out))
    assert storage.getSize() == len(s["time"]) and not storage.isInDegrees()
    column = osim.ArrayDouble()
    storage.getDataColumn("rail2_translation", column)
    stored = np.array([column.get(i) for i in range(column.getSize())])
    np.testing.assert_allclose(stored, data[:, 1 + 12], atol=0, rtol=0)

    engine = engine_module.load(builds[arm] / "meii_exo.osim")
    frames = np.linspace(0, len(data) - 1, 20).astype(int)
    errors = engine.constraint_errors(data[frames, 1:19])  # the weld's too: the wrist body
    assert errors.shape == (20, 6 + 6)
    assert np.max(np.abs(errors)) < 1e-9, np.max(np.abs(errors))


def test_a_tampered_frame_opens_the_loops(builds, tmp_path):
    """The constraint check can fail: a wrong dependent coordinate leaves the loop open."""
    from meii_model.engines import opensim_engine as engine_module
    out = tmp_path / "trial.mot"
    motion.convert(encoder_csv(tmp_path / "trial.csv", session(50)), builds["right"], out)
    _, _, data = read_mot(out)
    q = data[:5, 1:19].copy()
    q[:, COORDINATE_NAMES.index("bearing1_yaw")] += 1e-6
    engine = engine_module.load(builds["right"] / "meii_exo.osim")
    assert np.max(np.abs(engine.constraint_errors(q))) > 1e-8


# --------------------------------------------------------------------------------------
# The numbers.


def test_encoder_and_anatomical_recordings_give_the_same_file(builds, tmp_path):
    s = session()
    anatomical = tmp_path / "a.mot"
    encoders = tmp_path / "e.mot"
    motion.convert(anatomical_csv(tmp_path / "a.csv", s, degrees=True), builds["right"],
                   anatomical)  # fmt: skip
    motion.convert(encoder_csv(tmp_path / "e.csv", s), builds["right"], encoders)
    meta_a, labels_a, data_a = read_mot(anatomical)
    meta_e, labels_e, data_e = read_mot(encoders)
    assert labels_a == labels_e
    assert (meta_a["source"], meta_e["source"]) == ("anatomical", "encoders")
    assert data_a.shape == data_e.shape == (len(s["time"]), 19 + 6)
    assert np.max(np.abs(data_a - data_e)) < 1e-9
    # and the columns are what they should be: input, inverse rails, defaults
    np.testing.assert_allclose(data_a[:, 0], s["time"], atol=1e-12)
    np.testing.assert_allclose(data_a[:, 1 + 5], s["elbow"], atol=1e-12)
    np.testing.assert_allclose(data_a[:, 1 + 7], s["forearm"], atol=1e-12)
    np.testing.assert_allclose(data_a[:, 1 + 11 : 1 + 14], rails_of(s), atol=1e-12)


def test_passive_columns_are_the_subject_settings_exactly(builds, tmp_path):
    out = tmp_path / "p.mot"
    motion.convert(anatomical_csv(tmp_path / "p.csv", session(30)), builds["right"], out)
    _, _, data = read_mot(out)
    manifest = json.loads((builds["right"] / "manifest.json").read_text(encoding="utf-8"))
    for entry in manifest["coordinates"]:
        if entry["role"] == PASSIVE:
            assert np.all(data[:, entry["q"]] == entry["default"]), entry["name"]
    shoulder = data[0, 1 + COORDINATE_NAMES.index("shoulder_abduction")]
    assert shoulder == pytest.approx(30.0 * DEG, abs=1e-15)  # the subject file, not zero


pose = st.tuples(st.floats(-30 * DEG, 30 * DEG), st.floats(-30 * DEG, 30 * DEG),
                 st.floats(0.07, 0.115))  # fmt: skip


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=pose, end=pose, frames=st.integers(2, 60), chunk=st.integers(1, 40),
       sliced=st.booleans())  # fmt: skip
def test_encoder_solve_equals_the_inverse_solution_for_any_chunking(
    start, end, frames, chunk, sliced
):
    """Any chunking of the solver (rps.CHUNK_POSES), with or without a progress callback,
    gives the closed-form inverse solution."""
    s = np.linspace(0.0, 1.0, frames)[:, None]
    wrist = np.array(start) + (np.array(end) - np.array(start)) * s
    inverse = solve_rps(wrist)
    if not np.all(inverse.ok):  # a rail outside its travel: not a motion to convert
        return
    elbow_forearm = np.column_stack([np.full(frames, -0.3), np.full(frames, 0.2)])
    info = motion.model_info(build_model())
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(rps, "CHUNK_POSES", chunk)
        result = motion.solve_motion(recording(np.hstack([elbow_forearm, inverse.q[:, 3:6]])),
                                     info, progress=_ignore if sliced else None)  # fmt: skip
    assert result.bad_count == 0, result.bad_rows()
    assert np.max(np.abs(result.q[:, 8:17] - serial_from_rps(inverse.q))) < 1e-9


def _ignore(stage: str, done: int, total: int) -> None:
    """A progress callback that draws nothing."""


#: A wrist path (alpha, beta, xc) whose frames after the first the level-wrist start (with
#: its continuation) cannot solve one by one: only the warm start along the recording can.
HARD_PATH = ((0.4152, 0.3725, -0.0037), (0.4029, 0.3958, -0.0076))


@functools.cache
def _hard_path():
    """The inverse solution along HARD_PATH, 30 frames."""
    start, end = (np.array(p) for p in HARD_PATH)
    inverse = solve_rps(start + (end - start) * np.linspace(0.0, 1.0, 30)[:, None])
    assert np.all(inverse.ok)
    return inverse


def test_the_hard_path_is_hard_frame_by_frame():
    """Solved alone from the level wrist, most of HARD_PATH's frames fail: the test below
    shows the warm start along the recording."""
    rails = _hard_path().q[:, 3:6]
    alone = solve_rps(rails, FORWARD, guess=None, workers=1)  # one chunk: warm start inside
    single = [solve_rps(rails[i : i + 1], FORWARD).status[0] for i in range(0, 30, 3)]
    assert np.all(alone.ok)
    assert single[0] == Status.OK and sum(s != Status.OK for s in single) >= 6  # hard indeed


@pytest.mark.parametrize("chunk", [16384, 3, 7])
@pytest.mark.parametrize("sliced", [False, True], ids=["one call", "progress"])
def test_frames_the_default_start_misses_are_solved_along_the_recording(chunk, sliced):
    """The forward solve follows the recording frame by frame: within the solver and across
    its chunks (rps.CHUNK_POSES), with or without a progress callback."""
    inverse = _hard_path()
    rails = inverse.q[:, 3:6]
    elbow_forearm = np.column_stack([np.full(30, -0.3), np.full(30, 0.2)])
    info = motion.model_info(build_model())
    calls = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(rps, "CHUNK_POSES", chunk)
        progress = (lambda *call: calls.append(call)) if sliced else None
        result = motion.solve_motion(recording(np.hstack([elbow_forearm, rails])), info,
                                     progress=progress)  # fmt: skip
    assert np.all(result.status == Status.OK), np.flatnonzero(result.status)
    assert np.max(np.abs(result.q[:, 8:17] - serial_from_rps(inverse.q))) < 1e-10
    if sliced:  # each of the solver's chunks, in order, then the end
        assert [c[1] for c in calls] == [*range(chunk, 30, chunk), 30]
        assert {(c[0], c[2]) for c in calls} == {("solving", 30)}


def test_degrees_and_radians_give_the_same_coordinates(builds, tmp_path):
    s = session(60)
    a, b = tmp_path / "deg.mot", tmp_path / "rad.mot"
    motion.convert(anatomical_csv(tmp_path / "deg.csv", s, degrees=True), builds["right"], a)
    motion.convert(anatomical_csv(tmp_path / "rad.csv", s, degrees=False), builds["right"], b)
    assert np.max(np.abs(read_mot(a)[2] - read_mot(b)[2])) < 1e-12


def test_same_input_gives_byte_identical_files(builds, tmp_path):
    src = encoder_csv(tmp_path / "trial.csv", session(80))
    first, second = tmp_path / "one" / "trial.mot", tmp_path / "two" / "trial.mot"
    first.parent.mkdir()
    second.parent.mkdir()
    motion.convert(src, builds["right"], first)
    motion.convert(src, builds["right"], second)
    assert first.read_bytes() == second.read_bytes()
    assert not list(tmp_path.rglob(".*.tmp"))  # no temporary file left behind


def test_progress_reports_every_stage_to_the_end(builds, tmp_path):
    calls = []
    src = encoder_csv(tmp_path / "trial.csv", session(100))
    motion.convert(src, builds["right"], tmp_path / "t.mot",
                   progress=lambda stage, done, total: calls.append((stage, done, total)))
    assert [c for c in calls if c[1] == c[2]] == [("solving", 100, 100), ("writing", 100, 100)]


# --------------------------------------------------------------------------------------
# The number formatter.


finite = st.floats(-8999.0, 8999.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(finite, min_size=3, max_size=3), min_size=2, max_size=40))
def test_format_rows_is_within_half_a_unit_of_the_12th_decimal(rows):
    values = np.array(rows)
    text = b"".join(motion.format_rows(list(values.T))).decode("ascii")
    lines = text.split("\n")
    assert lines[-1] == "" and len(lines) == len(rows) + 1
    back = np.array([[float(v) for v in line.split("\t")] for line in lines[:-1]])
    constant = np.all(values == values[0], axis=0)  # exact, round-off below 1e-15 as 0
    tolerance = np.where(constant, ZERO_SNAP, 5.0001e-13 * np.maximum(1.0, np.abs(values).max(0)))
    assert np.all(np.abs(back - values) <= tolerance)
    for line in lines[:-1]:  # fixed point: no exponent, no trailing zeros after the point
        for word in line.split("\t"):
            assert "e" not in word and not (("." in word) and word.endswith("0")), word


def test_format_rows_special_values():
    columns = [np.array([0.0, 0.001, 600.25, 1.7e9 + 0.5]),
               np.array([-0.0, 4e-13, -6e-13, 9.4]),
               np.array([-1234.5, 1.0, 12.0, 123.456]),
               np.array([0.5, 0.5, 0.5, 0.5])]  # fmt: skip
    text = b"".join(motion.format_rows(columns, delimiter=",")).decode("ascii")
    assert text.splitlines() == [
        "0,0,-1234.5,0.5", "0.001,0,1,0.5", "600.25,-0.000000000001,12,0.5",
        "1700000000.5,9.4,123.456,0.5",
    ]  # fmt: skip
    with pytest.raises(ValueError, match="NaN"):
        list(motion.format_rows([np.array([1.0, np.nan])]))


# --------------------------------------------------------------------------------------
# Bad rows: each stops the conversion with its row, its line and its reason.


def _session_columns(n: int = 12) -> dict[str, list]:
    s = session(n, seconds=n / 100)
    rails = rails_of(s)
    return {"time": list(s["time"]), "elbow_deg": list(s["elbow"] / DEG),
            "forearm_deg": list(s["forearm"] / DEG), "l1_m": list(rails[:, 0]),
            "l2_m": list(rails[:, 1]), "l3_m": list(rails[:, 2])}  # fmt: skip


#: (what to change in data row 6 (1-based), the reason's text)
BAD_ROWS = {
    "nan": ({"elbow_deg": math.nan}, "elbow_deg = nan: not a finite number"),
    "equal time": ({"time": "previous"}, "is not later than"),
    "earlier time": ({"time": -1.0}, "is not later than"),
    "rail beyond travel": ({"l1_m": 0.2}, "a rail length is outside its travel"),
    "rail below travel": ({"l2_m": 0.03}, "travel 0.05 .. 0.133 m"),
    "out of reach": ({"l1_m": 0.11799309, "l2_m": 0.08990918, "l3_m": 0.07359486},
                     "no working-mode assembly"),
    "elbow out of range": ({"elbow_deg": 10.0}, "elbow_flexion (q6) = "),
    "forearm out of range": ({"forearm_deg": -120.0}, "forearm_pronation (q8) = "),
    "not a number": ({"forearm_deg": "abc"}, "forearm_deg = 'abc' is not a number"),
    "empty cell": ({"l3_m": ""}, "l3_m = '' is not a number"),
}  # fmt: skip


def _write_with_bad_row(path: Path, change: dict, row: int = 6, preamble: str = "") -> Path:
    columns = _session_columns()
    for key, value in change.items():
        columns[key][row - 1] = columns[key][row - 2] if value == "previous" else value
    names = list(columns)
    lines = [",".join(v if isinstance(v, str) else repr(float(v)) for v in values)
             for values in zip(*columns.values(), strict=True)]  # fmt: skip
    path.write_text(preamble + ",".join(names) + "\n" + "\n".join(lines) + "\n", "utf-8")
    return path


@pytest.mark.parametrize("case", list(BAD_ROWS))
def test_a_bad_row_stops_the_conversion_with_its_row_line_and_reason(builds, tmp_path, case):
    change, reason = BAD_ROWS[case]
    src = _write_with_bad_row(tmp_path / "bad.csv", change)
    out = tmp_path / "bad.mot"
    result = run("motion", src, "--model", builds["right"], "-o", out)
    assert result.exit_code == 2, result.output
    message = result.stderr.strip()
    assert len(message.splitlines()) == 1 and message.startswith("meii-model: error: ")
    assert "row 6 (line 7): " in message and reason in message, message
    assert "--skip-bad" in message
    assert not out.exists()


def test_a_row_with_the_wrong_number_of_values_is_bad(builds, tmp_path):
    src = _write_with_bad_row(tmp_path / "bad.csv", {})
    text = src.read_text().splitlines()
    text[3] = text[3].rsplit(",", 1)[0]  # data row 3 loses its last value
    src.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"row 3 \(line 4\): 5 values; the header has 6"):
        motion.convert(src, builds["right"], tmp_path / "x.mot")


def test_line_numbers_count_comments_and_blank_lines(builds, tmp_path):
    src = _write_with_bad_row(tmp_path / "bad.csv", {"elbow_deg": math.nan},
                              preamble="# subject 7\n# session 2\n\n")  # fmt: skip
    lines = src.read_text().split("\n")
    lines.insert(6, "")  # an empty line between data rows 2 and 3
    src.write_text("\n".join(lines))
    with pytest.raises(InputError, match=r"row 6 \(line 11\): elbow_deg = nan"):
        motion.convert(src, builds["right"], tmp_path / "x.mot")


def test_skip_bad_leaves_out_exactly_the_bad_rows_and_lists_them(builds, tmp_path):
    columns = _session_columns(12)
    bad = {3: ("elbow_deg", math.nan), 5: ("l1_m", 0.2), 8: ("time", 0.0),
           11: ("forearm_deg", "x")}  # fmt: skip
    for row, (key, value) in bad.items():
        columns[key][row - 1] = value
    good = [r for r in range(1, 13) if r not in bad]
    src = tmp_path / "skip.csv"
    rows = zip(*columns.values(), strict=True)
    src.write_text(",".join(columns) + "\n" + "".join(
        ",".join(v if isinstance(v, str) else repr(float(v)) for v in r) + "\n" for r in rows))
    out = tmp_path / "skip.mot"
    result = run("motion", src, "--model", builds["right"], "-o", out, "--skip-bad")
    assert result.exit_code == 0, result.stderr
    assert f"skipped {len(bad)} bad rows of 12:" in result.stderr
    for row in bad:
        assert f"row {row} (line {row + 1}): " in result.stderr
    meta, _, data = read_mot(out)
    assert meta["skipped_rows"] == str(len(bad)) and meta["nRows"] == str(len(good))
    np.testing.assert_allclose(data[:, 0], np.array(_session_columns(12)["time"])[
        [r - 1 for r in good]], atol=1e-12)  # fmt: skip


def test_skip_bad_lists_the_first_rows_and_counts_the_rest(builds, tmp_path):
    columns = _session_columns(12)
    for row in range(2, 12):
        columns["l3_m"][row - 1] = 0.01
    src = tmp_path / "many.csv"
    src.write_text(",".join(columns) + "\n" + "".join(
        ",".join(map(repr, map(float, r))) + "\n" for r in zip(*columns.values(), strict=True)))
    result = run("motion", src, "--model", builds["right"], "-o", tmp_path / "m.mot",
                 "--skip-bad")  # fmt: skip
    assert result.exit_code == 0, result.stderr
    assert "skipped 10 bad rows of 12:" in result.stderr
    assert f"... and {10 - motion.REPORT_ROWS} more" in result.stderr
    assert result.stderr.count("(line ") == motion.REPORT_ROWS


def test_every_row_bad_is_an_error_even_with_skip_bad(builds, tmp_path):
    src = write_csv(tmp_path / "all.csv", {"time": [0.0, 1.0], "elbow_rad": [0.0, 0.0],
                    "forearm_rad": [0.0, 0.0], "l1_m": [0.3, 0.3], "l2_m": [0.1, 0.1],
                    "l3_m": [0.1, 0.1]})  # fmt: skip
    with pytest.raises(InputError, match="every row is bad"):
        motion.convert(src, builds["right"], tmp_path / "x.mot", skip_bad=True)


# --------------------------------------------------------------------------------------
# Headers.


HEADERS = {
    "no time": ("elbow_rad,forearm_rad,l1_m,l2_m,l3_m", None, "no time column"),
    "missing rail": ("time,elbow_rad,forearm_rad,l1_m,l2_m", None, "no complete column set"),
    "wrong unit": ("time,elbow_rads,forearm_rad,l1_m,l2_m,l3_m", None, "no complete column"),
    "two units": ("time,elbow_rad,elbow_deg,forearm_rad,l1_m,l2_m,l3_m", None,
                  "elbow_rad and elbow_deg both give elbow"),
    "both sets": ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m,alpha_rad,beta_rad,xc_m", None,
                  "both column sets (give --from)"),
    "from mismatch": ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m", "anatomical",
                      "--from anatomical needs"),
    "repeated": ("time,time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m", None, "given twice"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(HEADERS))
def test_a_wrong_header_names_the_columns_found_and_what_is_allowed(builds, tmp_path, case):
    header, source, reason = HEADERS[case]
    src = tmp_path / "h.csv"
    src.write_text(header + "\n" + ",".join(["0.1"] * len(header.split(","))) + "\n")
    args = ["motion", src, "--model", builds["right"], "-o", tmp_path / "h.mot"]
    result = run(*args, *(["--from", source] if source else []))
    assert result.exit_code == 2
    message = result.stderr.strip()
    assert reason in message, message
    if case not in ("two units", "repeated"):
        assert f"found columns: {header.replace(',', ', ')}" in message
        assert "allowed: time (s) and either encoders: elbow_rad|deg" in message


def test_from_picks_one_set_of_a_file_with_both_and_extra_columns_are_ignored(builds, tmp_path):
    s = session(30)
    rails = rails_of(s)
    src = write_csv(tmp_path / "both.csv", {
        "time": s["time"], "elbow_rad": s["elbow"], "forearm_rad": s["forearm"],
        "l1_m": rails[:, 0], "l2_m": rails[:, 1], "l3_m": rails[:, 2],
        "alpha_rad": s["alpha"], "beta_rad": s["beta"], "xc_m": s["xc"],
        "elbow_torque_nm": np.zeros(30),
    })  # fmt: skip
    outs = {}
    for source in motion.SOURCES:
        outs[source] = tmp_path / f"{source}.mot"
        result = run("motion", src, "--model", builds["right"], "-o", outs[source],
                     "--from", source)  # fmt: skip
        assert result.exit_code == 0, result.stderr
        assert "ignored columns: " in result.stderr and "elbow_torque_nm" in result.stderr
    a, e = (read_mot(outs[k]) for k in (motion.ANATOMICAL, motion.ENCODERS))
    assert (a[0]["source"], e[0]["source"]) == ("anatomical", "encoders")
    assert np.max(np.abs(a[2] - e[2])) < 1e-9


def test_default_output_is_the_input_with_suffix_mot(builds, tmp_path):
    src = encoder_csv(tmp_path / "walk.csv", session(10))
    result = run("motion", src, "--model", builds["right"])
    assert result.exit_code == 0, result.stderr
    assert (tmp_path / "walk.mot").is_file() and "wrote " in result.output


def test_a_header_only_file_is_an_error(builds, tmp_path):
    src = tmp_path / "empty.csv"
    src.write_text("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n\n")
    with pytest.raises(InputError, match=r"no data rows after the header \(line 1\)"):
        motion.convert(src, builds["right"], tmp_path / "x.mot")


# --------------------------------------------------------------------------------------
# The model's coordinates, from the manifest.


def test_manifest_and_model_give_the_same_coordinates(builds):
    for arm, folder in builds.items():
        from_manifest = motion.load_model_info(folder)
        model = motion.model_info(build_model(arm, _subject(folder)))
        assert from_manifest.coordinates == model.coordinates
        assert from_manifest.arm == arm and from_manifest.robot_name == f"meii_exo_{arm}"


def _subject(folder: Path):
    from meii_model.robot.subject import SubjectSettings

    data = json.loads((folder / "manifest.json").read_text())["subject"]
    return SubjectSettings(**data)


TAMPERED = {
    "role": (lambda e: e[5].update(role="passive"), "q6 elbow_flexion is passive revolute"),
    "kind": (lambda e: e[11].update(type="revolute"), "q12 rail1_translation is actuated rev"),
    "missing": (lambda e: e.pop(17), "expected q1..q18 once each"),
    "default": (lambda e: e[0].update(default=9.0), "lower <= default <= upper"),
    "no range": (lambda e: e[2].pop("range"), "coordinate q3"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(TAMPERED))
def test_a_manifest_that_does_not_match_table_6_is_refused(builds, tmp_path, case):
    tamper, reason = TAMPERED[case]
    data = json.loads((builds["right"] / "manifest.json").read_text())
    tamper(data["coordinates"])
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=reason.replace("(", r"\(")):
        motion.load_model_info(tmp_path)


def test_a_folder_without_manifest_is_an_error(tmp_path):
    result = run("motion", write_csv(tmp_path / "x.csv", {"time": [0.0]}), "--model", tmp_path)
    assert result.exit_code == 2 and "no manifest" in result.stderr


def test_the_motion_columns_follow_table_6():
    """q6, q8 from the input and q9..q17 from the RPS solution: the indices the module uses."""
    assert COORDINATES[motion.ELBOW_INDEX].name == "elbow_flexion"
    assert COORDINATES[motion.FOREARM_INDEX].name == "forearm_pronation"
    assert [c.q for c in COORDINATES[motion.SERIAL_SLICE]] == list(range(9, 18))
    assert motion.GIVEN[motion.ENCODERS] == FORWARD


def test_windows_line_ends_and_a_byte_order_mark_read_the_same(builds, tmp_path):
    plain = encoder_csv(tmp_path / "plain.csv", session(40))
    windows = tmp_path / "windows.csv"
    windows.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes().replace(b"\n", b"\r\n"))
    a, b = motion.read_recording(plain), motion.read_recording(windows)
    assert a.source == b.source == motion.ENCODERS
    assert np.array_equal(a.values, b.values) and np.array_equal(a.time, b.time)
    assert np.array_equal(a.lines, b.lines)


def test_a_file_that_is_not_utf8_is_an_error(builds, tmp_path):
    src = encoder_csv(tmp_path / "latin.csv", session(5))
    src.write_bytes(src.read_bytes() + b"0.9,\xe9,0,0,0,0\n")
    with pytest.raises(InputError, match="not a UTF-8 text file"):
        motion.convert(src, builds["right"], tmp_path / "x.mot")


def test_an_output_that_cannot_be_written_is_refused_first(builds, tmp_path):
    src = encoder_csv(tmp_path / "trial.csv", session(5))
    result = run("motion", src, "--model", builds["right"], "-o", tmp_path / "no" / "t.mot")
    assert result.exit_code == 2 and "does not exist" in result.stderr
    assert result.stderr.startswith("meii-model: error: -o ")
    with pytest.raises(InputError, match="is a folder"):
        motion.convert(src, builds["right"], tmp_path)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs a folder no one can write: /proc")
def test_an_unwritable_output_is_a_one_line_error(builds, tmp_path):
    src = encoder_csv(tmp_path / "trial.csv", session(5))
    result = run("motion", src, "--model", builds["right"], "-o", "/proc/trial.mot")
    assert result.exit_code == 2, result.output
    message = result.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in result.output
    assert message.startswith("meii-model: error: -o /proc/trial.mot: cannot write there (")


def test_a_conversion_that_fails_while_writing_leaves_nothing(builds, tmp_path):
    """The .mot goes through files.atomic_write: a failure midway (here the progress
    callback) leaves neither the file nor a temporary one."""
    src = encoder_csv(tmp_path / "trial.csv", session(20))

    def progress(stage, done, total):
        if stage == "writing":
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        motion.convert(src, builds["right"], tmp_path / "t.mot", progress=progress)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trial.csv"]


def test_importing_motion_is_light():
    """No lxml, no model, no manifest writer and no digit tables at import: they are loaded
    or built when a conversion needs them."""
    code = (
        "import json, sys\n"
        "from meii_model.commands import motion\n"
        "from meii_model.commands.motion import mot_format\n"
        "heavy = ('lxml', 'meii_model.robot.model', 'meii_model.writers.manifest')\n"
        "print(json.dumps([[m for m in heavy if m in sys.modules],\n"
        "                  mot_format._digits.cache_info().currsize]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=REPO)  # fmt: skip
    assert json.loads(done.stdout) == [[], 0]
