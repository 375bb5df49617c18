"""Bad input to any subcommand: one line on stderr, exit code 2, nothing written."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from meii_model_cli.main import cli


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _one_line(result, *fragments):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: "), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0]
    return lines[0]


@pytest.fixture
def poses(tmp_path):
    path = tmp_path / "poses.csv"
    path.write_text("alpha_deg,beta_deg,xc_m\n0,0,0.1\n")
    return path


def test_output_in_a_missing_folder(tmp_path, poses):
    missing = tmp_path / "nodir"
    _one_line(run("solve", "--input", poses, "--output", missing / "o.csv"),
              "--output", "does not exist")  # fmt: skip
    _one_line(run("render", tmp_path, "--arm", "right", "-o", missing / "x.png"),
              "-o", "does not exist")  # fmt: skip
    assert not missing.exists()


def test_render_wants_a_picture_suffix_and_a_build_folder(tmp_path):
    _one_line(run("render", tmp_path, "--arm", "right", "-o", tmp_path / "x.gif"), ".png",
              ".jpg", "its suffix")  # fmt: skip
    _one_line(run("render", tmp_path, "-o", tmp_path / "x.png"), "no manifest.json", "--arm")
    assert not (tmp_path / "x.png").exists()


def test_meshes_out_under_a_file(tmp_path, poses):
    _one_line(run("meshes", "--out", poses / "x"), "--out", "is a file, not a folder")


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("alpha_deg,beta_deg,xc_m\n", ["no data rows after the header"]),
        ("alpha_deg,beta_deg,xc_m\n0,0,0.1\n0,0\n", ["line 3", "2 values, the header has 3"]),
        ("alpha_deg,beta_deg,xc_m\n0,abc,0.1\n", ["line 2, column beta_deg", "'abc'"]),
    ],
)
def test_solve_csv_rows_are_named(tmp_path, text, fragments):
    src = tmp_path / "p.csv"
    src.write_text(text)
    _one_line(run("solve", "--input", src, "--output", tmp_path / "o.csv"), *fragments)
    assert not (tmp_path / "o.csv").exists()


def test_solve_help_states_units():
    text = run("solve", "--help").output
    assert "--alpha DEG" in text and "--beta DEG" in text and "--xc M" in text
    assert "--rails L1 L2 L3" in text and "in m" in text


def test_build_package_name_goes_with_package_uris(tmp_path):
    _one_line(run("build", "--out", tmp_path / "r", "--package-name", "my_pkg"),
              "--package-name my_pkg", "--mesh-uri package")  # fmt: skip
    assert not (tmp_path / "r").exists()
    ok = run("build", "--out", tmp_path / "p", "--mesh-uri", "package", "--package-name", "my_pkg",
             "--formats", "urdf")  # fmt: skip
    assert ok.exit_code == 0, ok.output
    assert "package://my_pkg/meshes/" in (tmp_path / "p" / "meii_exo.urdf").read_text()


def test_build_up_axis_is_y_or_z(tmp_path):
    _one_line(run("build", "--out", tmp_path / "x", "--up", "x"), "--up 'x'", "y, z")
    assert not (tmp_path / "x").exists()
    ok = run("build", "--out", tmp_path / "z", "--up", "z", "--formats", "urdf,mjcf")
    assert ok.exit_code == 0, ok.output
    manifest = (tmp_path / "z" / "manifest.json").read_text()
    assert '"up": "z"' in manifest and "world_y_up" in (tmp_path / "z" / "meii_exo.xml").read_text()
