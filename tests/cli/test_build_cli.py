"""``meii-model build``: exit codes, one-line errors, defaults, --force and --validate.

Exit codes: 0 success, 1 validation failed, 2 bad usage or bad input. Every rejected subject
file (unknown key, wrong type, NaN, infinity, out of range, unreachable neutral wrist) exits
with 2, names the key, the value and what is allowed on one stderr line, and leaves no output
folder behind.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from click.testing import CliRunner

from meii_model.writers import DEFAULT_FORMATS, FORMATS
from meii_model_cli.main import cli

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "subject.toml"


def run(*args: str):
    return CliRunner().invoke(cli, list(args))


def one_line_error(result, exit_code: int = 2) -> str:
    assert result.exit_code == exit_code, (result.exit_code, result.output, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("meii-model: error: ")
    return lines[0]


def listing(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


# --------------------------------------------------------------------------------------
# Success.


def test_default_output_is_build_arm_in_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run("build")
    assert result.exit_code == 0, result.stderr
    manifest = json.loads((tmp_path / "build" / "right" / "manifest.json").read_text())
    assert manifest["arm"] == "right"
    assert set(manifest["files"]) >= set(DEFAULT_FORMATS)
    assert "built the right arm into" in result.output and "meshes/ (" in result.output
    assert listing(tmp_path)[:2] == ["build", "build/right"]


def test_example_subject_file_builds(tmp_path):
    out = tmp_path / "left"
    result = run(
        "build", "--arm", "left", "--config", str(EXAMPLE), "--out", str(out),
        "--formats", "srdf,osim", "--mesh-uri", "package", "--package-name", "exo",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["arm"] == "left" and set(manifest["files"]) >= {"srdf", "osim"}
    assert "urdf" not in manifest["files"]
    assert manifest["xacro_args"]["mesh_prefix"] == "package://exo/meshes/left"


def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "right"
    assert run("build", "--out", str(out), "--formats", "srdf").exit_code == 0
    before = (out / "manifest.json").read_bytes()
    line = one_line_error(run("build", "--out", str(out), "--formats", "srdf"))
    assert str(out) in line and "--force" in line
    assert (out / "manifest.json").read_bytes() == before
    result = run("build", "--out", str(out), "--formats", "urdf", "--force")
    assert result.exit_code == 0, result.stderr
    assert (out / "meii_exo.urdf").is_file() and not (out / "meii_exo.srdf").exists()


def test_help_documents_every_option_with_units():
    result = run("build", "--help")
    assert result.exit_code == 0
    for option in ("--arm", "--config", "--out", "--formats", "--mesh-uri", "--package-name",
                   "--mesh-dir", "--up", "--force", "--validate", "--samples"):  # fmt: skip
        assert option in result.output, option
    assert "_deg" in result.output and "metres" in result.output


# --------------------------------------------------------------------------------------
# Bad subject files: exit 2, key + value + allowed range, no output folder.

BAD_SUBJECTS = {
    "unknown key": ("[passive]\ncart_y_m = 0.1\n", ["passive.cart_y_m", "allowed:", "cart_x_m"]),
    "unknown table": ("[wrist]\nalpha_deg = 1\n", ["[wrist]", "neutral, passive"]),
    "key above the tables": ("cart_x_m = 0.1\n[neutral]\n",
                             ["cart_x_m = 0.1", "outside any table", "[passive]"]),
    "unknown key above the tables": ("cart_y_m = 0.1\n", ["cart_y_m", "neutral, passive"]),
    "wrong type": ('[passive]\ncart_x_m = "0.1"\n', ["passive.cart_x_m = '0.1'", "-2 .. 2 m"]),
    "bool": ("[neutral]\nelbow_flexion_deg = true\n",
             ["neutral.elbow_flexion_deg = True", "-91.5 .. 3 deg"]),
    "nan": ("[neutral]\nwrist_flexion_deg = nan\n",
            ["neutral.wrist_flexion_deg = nan", "finite", "-32.5 .. 32.5 deg"]),
    "inf": ("[passive]\nslide_height_m = inf\n",
            ["passive.slide_height_m = inf", "finite", "0 .. 0.6 m"]),
    "-inf": ("[neutral]\nxc_m = -inf\n", ["neutral.xc_m = -inf", "0 .. 0.13 m"]),
    "above range": ("[neutral]\nforearm_pronation_deg = 108.5\n",
                    ["neutral.forearm_pronation_deg = 108.5", "-99 .. 108 deg"]),
    "below range": ("[passive]\ncounterweight_m = -0.01\n",
                    ["passive.counterweight_m = -0.01", "0 .. 0.15 m"]),
    "unreachable neutral": ("[neutral]\nxc_m = 0.13\nwrist_flexion_deg = 30\n",
                            ["wrist_flexion_deg = 30", "xc_m = 0.13", "0.050 .. 0.133 m"]),
    "not toml": ("[passive\n", ["not valid TOML"]),
}  # fmt: skip


@pytest.mark.parametrize("case", list(BAD_SUBJECTS))
@pytest.mark.parametrize("arm", ["right", "left"])
def test_bad_subject_files_exit_2_and_leave_nothing(tmp_path, case, arm):
    text, expected = BAD_SUBJECTS[case]
    config = tmp_path / "subject.toml"
    config.write_text(text, encoding="utf-8")
    out_parent = tmp_path / "out"
    out_parent.mkdir()
    line = one_line_error(run("build", "--arm", arm, "--config", str(config),
                              "--out", str(out_parent / arm)))  # fmt: skip
    assert str(config) in line
    for fragment in expected:
        assert fragment in line, (fragment, line)
    assert listing(out_parent) == []


def test_missing_subject_file(tmp_path):
    line = one_line_error(run("build", "--config", str(tmp_path / "nope.toml"),
                              "--out", str(tmp_path / "right")))  # fmt: skip
    assert "nope.toml: no such file" in line
    assert listing(tmp_path) == []


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--arm", "middle"], "--arm 'middle': allowed values are right, left"),
        (["--formats", "urdf,sdf"], "unknown format 'sdf'; allowed: urdf, xacro, srdf, osim"),
        (["--mesh-uri", "file"], "--mesh-uri 'file': allowed values are relative, package"),
        (["--mesh-uri", "package", "--package-name", "Bad-Name"], "--package-name 'Bad-Name'"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, args, fragment):
    line = one_line_error(run("build", "--out", str(tmp_path / "x"), *args))
    assert fragment in line
    assert listing(tmp_path) == []


def test_debug_shows_the_traceback(tmp_path):
    result = run("--debug", "build", "--arm", "middle", "--out", str(tmp_path / "x"))
    assert result.exit_code == 2
    assert "Traceback" in result.stderr and "InputError" in result.stderr


# --------------------------------------------------------------------------------------
# --validate.


def test_samples_must_be_positive(tmp_path):
    result = run("build", "--out", str(tmp_path / "r"), "--validate", "--samples", "0")
    assert result.exit_code == 2
    assert listing(tmp_path) == []


@pytest.mark.slow
def test_validate_passing_exits_0_and_prints_the_table(tmp_path, monkeypatch):
    """docs/validation.md's line, run where ``make build`` left its build/left (``--samples
    5`` added to keep the test short)."""
    text = (EXAMPLE.parents[1] / "docs" / "validation.md").read_text(encoding="utf-8")
    (line,) = [x for x in text.splitlines() if x.startswith("meii-model build ")]
    args = shlex.split(line.split("#")[0])[1:]
    monkeypatch.chdir(tmp_path)
    assert run("build", "--arm", "left", "--out", "build/left", "--formats", "srdf").exit_code == 0
    result = run(*args, "--samples", "5")
    out = tmp_path / "build" / "left"
    assert result.exit_code == 0, result.stderr
    assert "pass" in result.output and "tolerance" in result.output
    report = json.loads((out / "validation.json").read_text())
    assert report["samples"] == 5 and report["seed"] == 0


@pytest.mark.slow
def test_validate_failing_exits_1_and_keeps_the_build(tmp_path, monkeypatch):
    # A URDF whose massless links carry another inertial than the stated stand-in must fail.
    import numpy as np

    from meii_model.writers import urdf

    monkeypatch.setattr(urdf.Inertial, "stand_in",
                        classmethod(lambda cls: cls(2e-9, np.zeros(3), 1e-12 * np.eye(3))))
    out = tmp_path / "right"
    result = run("build", "--out", str(out), "--validate", "--samples", "3")
    assert result.exit_code == 1
    assert "validation of" in result.stderr and "meii_exo.urdf" in result.output
    assert (out / "manifest.json").is_file()  # kept, to be inspected


def test_enumerated_options_are_choices_in_the_help_and_the_completion():
    """--arm and --mesh-uri list their values; --formats completes each item of its list."""
    import click

    from meii_model_cli.commands import build as build_command

    text = run("build", "--help").output
    assert "--arm [right|left]" in text and "--mesh-uri [relative|package]" in text
    ctx = click.Context(build_command.command)
    formats = next(p for p in build_command.command.params if p.name == "formats")
    assert [c.value for c in formats.type.shell_complete(ctx, formats, "urdf,x")] == ["urdf,xacro"]
    assert [c.value for c in formats.type.shell_complete(ctx, formats, "")] == list(FORMATS)
    arm = next(p for p in build_command.command.params if p.name == "arm")
    assert [c.value for c in arm.type.shell_complete(ctx, arm, "l")] == ["left"]
