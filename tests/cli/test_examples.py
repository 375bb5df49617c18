"""The README's examples run on the files in examples/."""

from __future__ import annotations

import importlib.util

import pytest
from click.testing import CliRunner

from meii_model_cli.main import cli
from tests.conftest import REPO

EXAMPLES = REPO / "examples"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_example_files_are_a_fresh_generation():
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, text in module.texts().items():
        assert (EXAMPLES / name).read_text(encoding="utf-8") == text, name


@pytest.fixture(scope="module")
def left_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("examples") / "left"
    result = run("build", "--arm", "left", "--config", EXAMPLES / "subject.toml", "--out", out)
    assert result.exit_code == 0, result.output
    return out


def test_readme_motion_example(left_build, tmp_path):
    out = tmp_path / "trial.mot"
    result = run("motion", EXAMPLES / "trial_encoders.csv", "--model", left_build, "-o", out,
                 "--from", "encoders")  # fmt: skip
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "inDegrees=no" in text and "elbow_flexion" in text


def test_readme_solve_example(tmp_path):
    out = tmp_path / "solved.csv"
    result = run("solve", "--input", EXAMPLES / "poses.csv", "--output", out)
    assert result.exit_code == 0, result.output
    assert "20 ok, 0 not ok" in result.output
