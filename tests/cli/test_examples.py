"""The README's examples run on the files in examples/."""

from __future__ import annotations

import importlib.util
import re
import shlex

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


@pytest.fixture(scope="module")
def left_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("examples") / "left"
    result = run("build", "--arm", "left", "--config", EXAMPLES / "subject.toml", "--out", out)
    assert result.exit_code == 0, result.output
    return out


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
