"""solve --input/--output and motion stream their files block by block: the bytes are those
of the whole file processed at once, whatever the block size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meii_model.commands import motion, pose_csv
from meii_model.commands.motion import conversion
from meii_model.files import csv_input
from meii_model.robot.physics import wrist_values


def _poses(path, rows: int):
    t = (np.arange(rows) * 0.01).tolist()
    alpha = (20 * np.sin(t)).tolist()
    beta = (15 * np.cos(0.7 * np.array(t))).tolist()
    xc = (0.085 + 0.01 * np.sin(0.3 * np.array(t))).tolist()
    alpha[7] = 80.0  # out of reach: a row that is not ok
    lines = ["# a recording", "time,alpha_deg,beta_deg,xc_m"]
    lines += [f"{a!r},{b!r},{c!r},{d!r}" for a, b, c, d in zip(t, alpha, beta, xc, strict=True)]
    lines.insert(60, "")  # a blank line inside the data
    path.write_text("\n".join(lines) + "\n")
    return path


def test_solve_output_is_the_same_for_any_block_size(tmp_path, monkeypatch):
    src = _poses(tmp_path / "p.csv", 400)
    whole = pose_csv.solve_file(src, tmp_path / "whole.csv")
    monkeypatch.setattr(csv_input, "BLOCK_BYTES", 512)  # many blocks, cut mid-line
    parts = pose_csv.solve_file(src, tmp_path / "parts.csv")
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "parts.csv").read_bytes()
    assert whole == parts and whole.rows == 400 and whole.not_ok == 1


def test_solve_output_reads_back_exactly(tmp_path):
    """Every float is written with the digits that read back as the same double."""
    from meii_model.kinematics.rps import solve_rps

    src = _poses(tmp_path / "p.csv", 50)
    pose_csv.solve_file(src, tmp_path / "o.csv")
    data = np.genfromtxt(tmp_path / "o.csv", delimiter=",", names=True, dtype=None,
                         encoding="utf-8")  # fmt: skip
    table = pose_csv.read_poses(src)
    expected = solve_rps(table.values)
    ok = expected.status == 0
    np.testing.assert_array_equal(data["l1_m"][ok], expected.q[ok, 3])
    assert list(data["status"][~ok]) != ["ok"] and (~ok).sum() == 1


def test_a_bad_value_in_a_late_block_names_its_line(tmp_path, monkeypatch):
    src = _poses(tmp_path / "p.csv", 300)
    lines = src.read_text().splitlines()
    lines[250] = lines[250].replace(",", ",x", 1)
    src.write_text("\n".join(lines) + "\n")
    monkeypatch.setattr(csv_input, "BLOCK_BYTES", 700)
    from meii_model.errors import InputError

    with pytest.raises(InputError, match=r"line 251, column alpha_deg"):
        pose_csv.solve_file(src, tmp_path / "o.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv"]


def _recording(path, rows: int):
    t = (np.arange(rows) * 0.001).tolist()
    lines = ["time,elbow_rad,forearm_rad,alpha_rad,beta_rad,xc_m"]
    for k, x in enumerate(t):
        time = x if k != 300 else 0.0  # time going back, in a later block than row 1
        alpha = 0.3 * math.sin(5 * x) if k != 120 else float("nan")
        lines.append(f"{time!r},{-0.5 + 0.2 * math.sin(x)!r},{0.3 * math.cos(x)!r},{alpha!r},"
                     f"{0.2 * math.sin(3 * x)!r},{0.085 + 0.005 * math.sin(2 * x)!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    from meii_model.commands.build import build

    return build("right", out=tmp_path_factory.mktemp("model") / "right", formats="srdf").out_dir


def test_motion_is_the_same_streamed_and_whole(model_dir, tmp_path, monkeypatch):
    """Small blocks give the bytes that one block gives, and that the whole recording
    solved at once and written by write_mot gives; bad rows across blocks are found."""
    src = _recording(tmp_path / "rec.csv", 400)
    for name in ("one", "many", "whole"):
        (tmp_path / name).mkdir()
    one = motion.convert(src, model_dir, tmp_path / "one" / "t.mot", skip_bad=True)
    monkeypatch.setattr(conversion, "BLOCK_BYTES", 2000)
    many = motion.convert(src, model_dir, tmp_path / "many" / "t.mot", skip_bad=True)
    streamed = (tmp_path / "many" / "t.mot").read_bytes()
    assert (tmp_path / "one" / "t.mot").read_bytes() == streamed
    assert one.skipped == many.skipped == 2 and many.rows == 400
    assert [b.row for b in many.bad_rows] == [121, 301]
    assert "not later than" in many.bad_rows[1].reason
    info = motion.load_model_info(model_dir)
    whole = motion.solve_motion(motion.read_recording(src), info)
    ok = whole.ok
    assert list(np.flatnonzero(~ok) + 1) == [121, 301]
    meta = streamed.decode().split("endheader")[0]
    header = dict(line.split("=", 1) for line in meta.splitlines() if "=" in line)
    q = np.column_stack([whole.q[ok], wrist_values(whole.q[ok])])  # and the wrist body's
    motion.write_mot(tmp_path / "whole" / "t.mot", whole.recording.time[ok], q,
                     info.columns, {k: v for k, v in header.items()
                      if k not in ("version", "nRows", "nColumns", "inDegrees")})  # fmt: skip
    assert (tmp_path / "whole" / "t.mot").read_bytes() == streamed


def test_the_fast_text_reads_as_the_exact_one(tmp_path):
    """orjson with marker numbers for the integers and the statuses gives the values, the
    iterations and the statuses that ``%r`` gives, NaN rows and varying iterations
    included (a forward solve)."""
    import csv

    from meii_model.kinematics.rps import FORWARD, solve_rps

    rails = np.array([[0.12, 0.12, 0.12], [0.11, 0.125, 0.1], [0.3, 0.1, 0.1],
                      [np.nan, 0.12, 0.12], [0.115, 0.118, 0.121]])  # fmt: skip
    table = pose_csv.PoseTable(FORWARD, rails, np.arange(5.0) * 1e-5)
    sol = solve_rps(rails, given=FORWARD)
    assert len(set(sol.status.tolist())) > 1 and len(set(sol.iterations.tolist())) > 1
    fast = list(csv.reader(pose_csv._text(table, sol).decode().splitlines()))
    exact = list(csv.reader(pose_csv._text_repr(table, sol).decode().splitlines()))
    assert len(fast) == len(exact) == 5
    for a, b in zip(fast, exact, strict=True):
        assert a[-1] == b[-1] and a[-3] == b[-3]  # status, iterations: the same text
        np.testing.assert_array_equal(np.array(a[:-1], float), np.array(b[:-1], float))
