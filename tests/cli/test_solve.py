"""``meii-model solve``: one pose, rails, CSV files, and the errors."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from meii_model.kinematics.rps import FORWARD, solve_rps
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model_cli.main import cli


def run(*args):
    return CliRunner().invoke(cli, list(args))


def test_pose_json_is_si_and_matches_the_library():
    result = run("solve", "--alpha", "10", "--beta", "-5", "--xc", "0.1", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    expected = solve_rps([math.radians(10), math.radians(-5), 0.1])
    assert list(data["rps"]) == ["theta1", "theta2", "theta3", "l1", "l2", "l3", "alpha", "beta",
                                 "gamma", "xc", "yc", "zc"]  # fmt: skip
    np.testing.assert_array_equal(list(data["rps"].values()), expected.q[0])
    assert list(data["serial"]) == [f"q{k}" for k in range(9, 18)]
    np.testing.assert_array_equal(list(data["serial"].values()), serial_from_rps(expected.q)[0])
    assert data["rps"]["alpha"] == math.radians(10)
    assert data["iterations"] == 0 and data["residual"] < 1e-15


def test_rails_give_the_forward_solution():
    pose = solve_rps([0.1, 0.05, 0.1])
    rails = [repr(float(v)) for v in pose.q[0, 3:6]]
    result = run("solve", "--rails", *rails, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["rps"]["alpha"] == pytest.approx(0.1, abs=1e-11)
    assert data["rps"]["xc"] == pytest.approx(0.1, abs=1e-11)
    assert data["iterations"] >= 1


def test_text_output_labels_units():
    result = run("solve", "--alpha", "0", "--beta", "0", "--xc", "0.1")
    assert result.exit_code == 0
    assert "alpha   +0.000000000 rad  (+0.000000 deg)" in result.output
    assert "q12" in result.output and " m\n" in result.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--alpha", "10", "--beta", "5", "--xc", "0.13"], "outside its travel"),
        (["--alpha", "10"], "missing --beta, --xc"),
        (["--rails", "0.12", "0.12", "0.3"], "outside its travel"),
        (["--alpha", "1", "--beta", "1", "--xc", "0.1", "--rails", "0.1", "0.1", "0.1"],
         "exactly one of"),
        (["--alpha", "nan", "--beta", "0", "--xc", "0.1"], "NaN or infinite"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, message):
    result = run("solve", *args)
    assert result.exit_code == 2
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert "Traceback" not in result.output


def _write_csv(path, header, rows):
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def test_csv_round_trip_inverse_then_forward(tmp_path):
    src = tmp_path / "poses.csv"
    rows = [[0.0, 10.0, -5.0, 0.1], [0.01, 0.0, 0.0, 0.095], [0.02, 5.0, 20.0, 0.13]]
    _write_csv(src, ["time", "alpha_deg", "beta_deg", "xc_m"], rows)
    out = tmp_path / "solved.csv"
    result = run("solve", "--input", str(src), "--output", str(out))
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"solved 3 poses into {out}: 2 ok, 1 not ok")
    with out.open() as fh:
        table = list(csv.DictReader(fh))
    assert list(table[0])[:4] == ["time", "theta1_rad", "theta2_rad", "theta3_rad"]
    assert list(table[0])[-12:] == ["q9_rad", "q10_rad", "q11_rad", "q12_m", "q13_m", "q14_m",
                                    "q15_rad", "q16_rad", "q17_rad", "iterations", "residual",
                                    "status"]  # fmt: skip
    assert [r["status"] for r in table] == ["ok", "ok", "rail_out_of_travel"]
    assert float(table[1]["time"]) == 0.01
    assert float(table[0]["alpha_rad"]) == math.radians(10.0)
    # rails back in: the forward solve returns the same poses
    rails = tmp_path / "rails.csv"
    rail_rows = [[r["l1_m"], r["l2_m"], r["l3_m"]] for r in table[:2]]
    _write_csv(rails, ["l1_m", "l2_m", "l3_m"], rail_rows)
    out2 = tmp_path / "forward.csv"
    assert run("solve", "--input", str(rails), "--output", str(out2)).exit_code == 0
    with out2.open() as fh:
        back = list(csv.DictReader(fh))
    for a, b in zip(table[:2], back, strict=True):
        assert float(b["alpha_rad"]) == pytest.approx(float(a["alpha_rad"]), abs=1e-11)
        assert b["status"] == "ok"


def test_csv_wrong_header_is_rejected_and_writes_nothing(tmp_path):
    src = tmp_path / "bad.csv"
    _write_csv(src, ["alpha", "beta", "xc"], [[1, 2, 3]])
    out = tmp_path / "out.csv"
    result = run("solve", "--input", str(src), "--output", str(out))
    assert result.exit_code == 2
    assert "header alpha,beta,xc is not one of" in result.output
    assert not out.exists()


def test_csv_matches_batch_api(tmp_path):
    rng = np.random.default_rng(1)
    values = np.stack([rng.uniform(-0.3, 0.3, 20), rng.uniform(-0.3, 0.3, 20),
                       rng.uniform(0.08, 0.11, 20)], axis=1)  # fmt: skip
    src = tmp_path / "p.csv"
    text_rows = [[repr(float(v)) for v in row] for row in values]
    _write_csv(src, ["alpha_rad", "beta_rad", "xc_m"], text_rows)
    out = tmp_path / "o.csv"
    assert run("solve", "--input", str(src), "--output", str(out)).exit_code == 0
    data = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    expected = solve_rps(values)
    np.testing.assert_array_equal(data["l2_m"], expected.q[:, 4])
    back = solve_rps(np.stack([data["l1_m"], data["l2_m"], data["l3_m"]], 1), given=FORWARD)
    np.testing.assert_allclose(back.q, expected.q, atol=1e-11)


def test_csv_with_a_byte_order_mark_and_windows_line_ends_reads_the_same(tmp_path):
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    _write_csv(plain, ["time", "alpha_deg", "beta_deg", "xc_m"], [[0.0, 10.0, -5.0, 0.1]])
    plain.write_bytes(plain.read_bytes().replace(b"\r\n", b"\n"))  # csv.writer ends \r\n
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes().replace(b"\n", b"\r\n"))
    outs = []
    for src in (plain, bom):
        outs.append(tmp_path / f"{src.stem}.out.csv")
        result = run("solve", "--input", str(src), "--output", str(outs[-1]))
        assert result.exit_code == 0, result.output
        assert "1 ok, 0 not ok" in result.output
    assert outs[0].read_bytes() == outs[1].read_bytes()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs a folder no one can write: /proc")
def test_csv_output_that_cannot_be_written_is_one_line_exit_2(tmp_path):
    src = tmp_path / "p.csv"
    _write_csv(src, ["l1_m", "l2_m", "l3_m"], [[0.12, 0.12, 0.12]])
    for out, message in (("/proc/solved.csv", "--output /proc/solved.csv: cannot write there ("),
                         (str(tmp_path / "no" / "s.csv"), "does not exist")):  # fmt: skip
        result = run("solve", "--input", str(src), "--output", out)
        assert result.exit_code == 2, result.output
        assert len(result.output.strip().splitlines()) == 1 and message in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv"]  # no temporary file


def test_csv_of_one_pose_says_pose(tmp_path):
    src, out = tmp_path / "one.csv", tmp_path / "one_solved.csv"
    _write_csv(src, ["alpha_deg", "beta_deg", "xc_m"], [[0.0, 0.0, 0.1]])
    result = run("solve", "--input", str(src), "--output", str(out))
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"solved 1 pose into {out}: 1 ok, 0 not ok"), result.output
