"""``meii-model validate DIR``: the table, validation.json, exit codes."""

from __future__ import annotations

import json

from click.testing import CliRunner

from meii_model.build import build
from meii_model_cli.main import cli


def test_a_clean_build_exits_0_with_the_table(tmp_path):
    out = build("left", out=tmp_path / "left").out_dir
    result = CliRunner().invoke(cli, ["validate", str(out), "--samples", "3", "--seed", "7"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["check", "worst", "error", "tolerance", "result"]
    assert any(line.startswith("mirror: left files") and line.endswith("pass") for line in lines)
    assert "PASSED" in result.stdout and "FAIL" not in result.stdout
    data = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert data["samples"] == 3 and data["seed"] == 7 and data["arm"] == "left"


def test_json_option_and_no_build(tmp_path):
    out = build("right", out=tmp_path / "right").out_dir
    target = tmp_path / "report.json"
    result = CliRunner().invoke(
        cli, ["validate", str(out), "--samples", "2", "--json", str(target), "--no-progress"]
    )
    assert result.exit_code == 0 and target.is_file()
    assert not (out / "validation.json").exists()
    missing = CliRunner().invoke(cli, ["validate", str(tmp_path / "nothing")])
    assert missing.exit_code == 2 and "not found" in missing.stderr


def test_samples_must_be_positive(tmp_path):
    result = CliRunner().invoke(cli, ["validate", str(tmp_path), "--samples", "0"])
    assert result.exit_code == 2 and "--samples" in result.stderr


def test_help_gives_units():
    result = CliRunner().invoke(cli, ["validate", "--help"])
    assert result.exit_code == 0
    for word in ("deg", "(m)", "rad", "--seed", "validation.json"):
        assert word in result.output
