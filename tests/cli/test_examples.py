"""The README's examples run on the files in examples/."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import re
import shlex
import shutil

import click
import pytest
from click.testing import CliRunner

from meii_model_cli.main import COMMANDS, cli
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


def readme_build_example() -> list[str]:
    """The README's build example, the command line of the ``sh`` block under ``### build``
    that builds the example subject, as its arguments."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("### build\n", 1)[1].split("\n### ", 1)[0]
    lines = re.findall(r"^meii-model build [^\n]*--config examples/subject\.toml[^\n]*$", section,
                       re.M)  # fmt: skip
    assert len(lines) == 1, lines
    return shlex.split(lines[0])[1:]


@pytest.fixture(scope="module")
def readme_build(tmp_path_factory):
    """The README's build example run exactly as written (``--validate`` and all), in a
    working directory that has the examples/ folder: (the build folder, the result)."""
    cwd = tmp_path_factory.mktemp("readme")
    shutil.copytree(EXAMPLES, cwd / "examples")
    with contextlib.chdir(cwd):
        result = CliRunner().invoke(cli, readme_build_example())
    return cwd / "build" / "left", result


@pytest.fixture(scope="module")
def left_build(readme_build):
    return readme_build[0]


def test_the_readme_build_example_validates(readme_build):
    """The left arm of examples/subject.toml, every file validated (the passive drop in
    MuJoCo against OpenSim's included), exit code 0."""
    assert readme_build_example() == ["build", "--arm", "left", "--config",
                                      "examples/subject.toml", "--out", "build/left", "--force",
                                      "--validate"]  # fmt: skip
    folder, result = readme_build
    assert result.exit_code == 0, result.output
    assert "FAIL" not in result.output
    report = json.loads((folder / "validation.json").read_text(encoding="utf-8"))
    assert report["passed"] and report["arm"] == "left"
    drop = [c for c in report["checks"] if c["name"].startswith("drop: mjcf/mujoco ~")]
    assert len(drop) == 2 and all(c["passed"] for c in drop)


def test_readme_motion_example(left_build, tmp_path, monkeypatch):
    """The README's motion line as written, in a checkout's layout (its build/left the one
    built from examples/subject.toml)."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    (line,) = [x for x in readme.splitlines() if x.startswith("meii-model motion examples/")]
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "left").symlink_to(left_build)
    (tmp_path / "examples").symlink_to(EXAMPLES)
    monkeypatch.chdir(tmp_path)
    result = run(*shlex.split(line)[1:])
    assert result.exit_code == 0, result.output
    out = tmp_path / "build" / "trial.mot"
    text = out.read_text()
    assert "inDegrees=no" in text and "elbow_flexion" in text
    # the summary counts what the file holds: q1..q18 and the wrist body's six
    assert "nColumns=25" in text and "frames of 18 coordinates and 6 auxiliary" in result.output


def test_readme_solve_example(tmp_path):
    out = tmp_path / "solved.csv"
    result = run("solve", "--input", EXAMPLES / "poses.csv", "--output", out)
    assert result.exit_code == 0, result.output
    assert "20 ok, 0 not ok" in result.output


def _readme_synopsis(command: str) -> set[str]:
    """The options written in the README's synopsis block of ``command``."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    found = re.search(rf"^### {command}\n\n```\n(.*?)```", text, re.S | re.M)
    assert found, f"README.md has no synopsis block under '### {command}'"
    return set(re.findall(r"(?<![\w-])--?[a-z][a-z-]*", found.group(1)))


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_synopsis_lists_every_option_and_no_other(command):
    written = _readme_synopsis(command)
    known = set()
    for param in cli.get_command(click.Context(cli), command).params:
        if isinstance(param, click.Option) and "--help" not in param.opts:
            names = {*param.opts, *param.secondary_opts}
            assert names & written, (command, sorted(names))
            known |= names
    assert written <= known, (command, sorted(written - known))


def test_the_examples_are_one_copy_shipped_with_the_package(tmp_path):
    """examples/ links to the package data, which an installed meii-model prints: there is
    no second copy to drift (the install test prints it from the wheel)."""
    from meii_model.files.resources import EXAMPLES as SHIPPED
    from meii_model.files.resources import example_bytes

    data = REPO / "meii_model" / "files" / "examples"
    assert sorted(p.name for p in data.iterdir()) == sorted(SHIPPED.values())
    for name, filename in SHIPPED.items():
        link = EXAMPLES / filename
        assert link.is_symlink() and link.resolve() == (data / filename).resolve()
        printed = run("example", name)
        assert printed.exit_code == 0 and printed.stdout_bytes == example_bytes(name)
        assert printed.stdout_bytes == (data / filename).read_bytes()
    out = tmp_path / "subject.toml"
    assert run("example", "subject", "-o", out).exit_code == 0
    assert out.read_bytes() == example_bytes("subject")
    listing = run("example")
    assert listing.exit_code == 0
    assert [line.split()[0] for line in listing.stdout.splitlines()] == list(SHIPPED)
    refused = run("example", "knee")
    assert refused.exit_code == 2 and "subject, poses, trial_encoders" in refused.stderr
