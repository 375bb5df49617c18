"""meii_model.files.csv_input: what ``solve --input`` and ``motion`` share, and pose_csv reading
the files motion reads (a byte-order mark, Windows line ends, comment lines)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meii_model.commands import pose_csv
from meii_model.commands.motion import recording
from meii_model.errors import InputError
from meii_model.files import csv_input
from meii_model.kinematics.rps import FORWARD, INVERSE, VARIABLE_UNITS

POSES = "time,alpha_deg,beta_deg,xc_m\n0,10,-5,0.1\n0.01,0,0,0.095\n"


def test_split_header_skips_a_byte_order_mark_comments_and_blank_lines():
    raw = csv_input.BOM + b"# exported\r\n\r\n time , \"alpha_deg\",xc_m\r\n1,2,3\r\n"
    header = csv_input.split_header(raw, "x.csv", "allowed")
    assert header.line == 3 and header.names == ["time", "alpha_deg", "xc_m"]
    assert raw[header.offset :] == b"1,2,3\r\n"
    with pytest.raises(InputError, match=r"^x\.csv: empty file: no header; allowed: a, b$"):
        csv_input.split_header(b"# only a comment\n\n", "x.csv", "a, b")


def test_decode_accepts_a_byte_order_mark_and_any_line_end():
    assert csv_input.decode(csv_input.BOM + b"a\r\nb\rc\n", "x") == "a\nb\nc\n"
    with pytest.raises(InputError, match=r"^x: not a UTF-8 text file"):
        csv_input.decode(b"\xe9", "x")


def test_units_are_si_factors_by_suffix():
    assert csv_input.si_factor("alpha_deg") == math.pi / 180
    assert csv_input.si_factor("alpha_rad") == csv_input.si_factor("xc_m") == 1.0
    assert csv_input.column_names("alpha", VARIABLE_UNITS["alpha"]) == ("alpha_rad", "alpha_deg")
    assert csv_input.column_names("l1", VARIABLE_UNITS["l1"]) == ("l1_m",)
    assert csv_input.in_column_unit("beta_deg", math.radians(-5)) == "-5 deg"
    assert csv_input.in_column_unit("l2_m", 0.12) == "0.12 m"
    assert recording.UNITS == {"elbow": "rad", "forearm": "rad", "l1": "m", "l2": "m",
                               "l3": "m", "alpha": "rad", "beta": "rad", "xc": "m"}  # fmt: skip


def test_reasons_name_the_line_the_column_and_the_value():
    assert csv_input.at_line("--input p.csv", 3) == "--input p.csv, line 3"
    assert csv_input.at_line("p.csv", 2, "xc_m") == "p.csv, line 2, column xc_m"
    assert csv_input.not_a_number("l3_m", " abc ") == "l3_m = 'abc' is not a number"
    assert csv_input.wrong_width(5, 6) == "5 values; the header has 6 columns"


def test_check_output_refuses_a_folder_and_a_missing_folder(tmp_path):
    assert csv_input.check_output(tmp_path / "a.csv", "-o") == tmp_path / "a.csv"
    with pytest.raises(InputError, match=r"^-o .*: is a folder"):
        csv_input.check_output(tmp_path, "-o")
    with pytest.raises(InputError, match=r"^--output .*: the folder .*no does not exist$"):
        csv_input.check_output(tmp_path / "no" / "a.csv", "--output")


def test_pose_csv_reads_a_byte_order_mark_and_windows_line_ends(tmp_path):
    plain = tmp_path / "plain.csv"
    plain.write_text(POSES, encoding="utf-8")
    windows = tmp_path / "windows.csv"
    windows.write_bytes(csv_input.BOM + POSES.replace("\n", "\r\n").encode("utf-8"))
    a, b = pose_csv.read_poses(plain), pose_csv.read_poses(windows)
    assert a.given == b.given == INVERSE
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.time, b.time)
    assert a.values[0, 0] == math.radians(10)


def test_pose_csv_errors_name_the_line_and_the_column(tmp_path):
    src = tmp_path / "p.csv"
    src.write_text("# rails\nl1_m,l2_m,l3_m\n0.1,0.1,0.1\n\n0.1,x,0.1\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"^--input .*p\.csv, line 5, column l2_m: 'x' is not a "
                                         r"number$"):  # fmt: skip
        pose_csv.read_poses(src)
    src.write_text("l1_m,l2_m,l3_m\n0.1,0.1\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"line 2: 2 values, the header has 3$"):
        pose_csv.read_poses(src)
    src.write_text("l1_m,l2_m,l3_m\n0.1,0.1,0.1\n", encoding="utf-8")
    assert pose_csv.read_poses(src).given == FORWARD
    src.write_text("", encoding="utf-8")
    with pytest.raises(InputError, match="empty file: no header; allowed: alpha_deg,beta_deg"):
        pose_csv.read_poses(src)


def test_output_columns_carry_the_units_of_their_quantities():
    assert pose_csv.RPS_COLUMNS[:6] == ("theta1_rad", "theta2_rad", "theta3_rad", "l1_m",
                                        "l2_m", "l3_m")  # fmt: skip
    assert pose_csv.RPS_COLUMNS[9:] == ("xc_m", "yc_m", "zc_m")
    assert pose_csv.SERIAL_COLUMNS == ("q9_rad", "q10_rad", "q11_rad", "q12_m", "q13_m",
                                       "q14_m", "q15_rad", "q16_rad", "q17_rad")  # fmt: skip
