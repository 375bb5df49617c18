"""The console script's group (version, help, error handling, lazy commands) and pyproject.toml."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

import meii_model
import meii_model_cli.commands
from meii_model.errors import InputError, SolverError, ValidationFailed
from meii_model_cli import main as cli_main
from meii_model_cli.commands._common import parse_csv_floats, parse_key_floats
from meii_model_cli.main import cli

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def pyproject() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)


@pytest.fixture
def dummy():
    """Registers a command ``dummy`` that raises the error named by its argument."""
    errors = {
        "input": InputError("--alpha: 'x' is not a number\nsecond line"),
        "solver": SolverError("no solution for alpha=80 deg"),
        "validation": ValidationFailed("check mass: 3 != 4"),
        "bug": RuntimeError("a bug"),
    }

    @click.command(name="dummy")
    @click.argument("what", default="none")
    def dummy_command(what: str) -> None:
        if what in errors:
            raise errors[what]
        click.echo(f"ok {what}")

    cli.add_command(dummy_command)
    yield dummy_command
    cli.commands.pop("dummy", None)


def test_version():
    result = CliRunner().invoke(cli, ["--version"])
    assert result.exit_code == 0
    assert result.output == f"meii-model {meii_model.__version__}\n"


def test_help_mentions_units_and_debug():
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    assert text.startswith("Usage: meii-model")
    assert "SI" in text and "degrees" in text
    assert "--debug" in text and "--version" in text


def test_the_bare_command_prints_the_help_as_pip_does():
    """``meii-model`` alone: the whole help, line by line, on stdout, exit code 0 (as
    ``pip``; not one folded error line)."""
    bare = CliRunner().invoke(cli, [])
    assert bare.exit_code == 0 and bare.stderr == ""
    assert bare.stdout == CliRunner().invoke(cli, ["--help"]).stdout
    lines = bare.stdout.splitlines()
    assert lines[0].startswith("Usage: meii-model") and len(lines) > 10
    assert any(line.split()[:1] == ["build"] for line in lines)  # one command per line


def test_usage_error_exits_2():
    result = CliRunner().invoke(cli, ["no-such-command"])
    assert result.exit_code == 2
    assert "No such command" in result.stderr


@pytest.mark.parametrize(
    ("what", "code", "message"),
    [
        ("input", 2, "--alpha: 'x' is not a number second line"),
        ("solver", 2, "no solution for alpha=80 deg"),
        ("validation", 1, "check mass: 3 != 4"),
    ],
)
def test_meii_error_is_one_line(dummy, what, code, message):
    result = CliRunner().invoke(cli, ["dummy", what])
    assert result.exit_code == code
    assert result.stderr == f"meii-model: error: {message}\n"
    assert result.stdout == ""
    assert "Traceback" not in result.output


def test_debug_shows_traceback(dummy):
    result = CliRunner().invoke(cli, ["--debug", "dummy", "validation"])
    assert result.exit_code == 1
    assert "Traceback (most recent call last)" in result.stderr
    assert "ValidationFailed: check mass: 3 != 4" in result.stderr
    assert "meii-model: error:" not in result.stderr


def test_debug_from_environment(dummy):
    result = CliRunner(env={"MEII_MODEL_DEBUG": "1"}).invoke(cli, ["dummy", "input"])
    assert result.exit_code == 2
    assert "Traceback" in result.stderr


def test_other_exceptions_are_not_swallowed(dummy):
    result = CliRunner().invoke(cli, ["dummy", "bug"])
    assert result.exit_code == 1
    assert isinstance(result.exception, RuntimeError)


def test_success_passes_through(dummy):
    result = CliRunner().invoke(cli, ["dummy", "fine"])
    assert result.exit_code == 0
    assert result.stdout == "ok fine\n"


def test_a_missing_command_module_is_an_error_not_hidden(monkeypatch):
    monkeypatch.setattr(cli_main, "COMMANDS", ("no_such_module_here",))
    ctx = click.Context(cli)
    assert cli.list_commands(ctx) == ["no_such_module_here"]
    with pytest.raises(ModuleNotFoundError, match="no_such_module_here"):
        cli.get_command(ctx, "no_such_module_here")
    assert cli.get_command(ctx, "_common") is None  # not a command


def test_commands_are_imported_lazily(monkeypatch, tmp_path):
    """A module in the commands package is listed and imported only when asked for."""
    (tmp_path / "fakecmd.py").write_text(
        "import click\n\n\n"
        "@click.command(help='A fake command.')\n"
        "def command():\n"
        "    click.echo('fake ran')\n"
    )
    package = meii_model_cli.commands
    monkeypatch.setattr(package, "__path__", [*package.__path__, str(tmp_path)])
    monkeypatch.setattr(cli_main, "COMMANDS", ("fakecmd",))
    monkeypatch.delitem(sys.modules, "meii_model_cli.commands.fakecmd", raising=False)
    importlib.invalidate_caches()

    ctx = click.Context(cli)
    assert cli.list_commands(ctx) == ["fakecmd"]
    assert "meii_model_cli.commands.fakecmd" not in sys.modules

    result = CliRunner().invoke(cli, ["--help"])
    assert "fakecmd" in result.output and "A fake command." in result.output
    result = CliRunner().invoke(cli, ["fakecmd"])
    assert result.exit_code == 0 and result.stdout == "fake ran\n"
    monkeypatch.delitem(sys.modules, "meii_model_cli.commands.fakecmd", raising=False)


def test_known_command_names():
    assert cli_main.COMMANDS == (
        "build", "validate", "solve", "meshes", "render", "motion", "couple", "dynamics",
        "example", "moco",
    )
    for name in cli_main.COMMANDS:
        command = cli.get_command(click.Context(cli), name)
        assert isinstance(command, click.Command), name


def test_main_runs_as_a_program():
    proc = subprocess.run(
        [sys.executable, "-m", "meii_model_cli.main", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"meii-model {meii_model.__version__}"


def test_main_exit_code():
    with pytest.raises(SystemExit) as info:
        cli_main.main(["--version"])
    assert info.value.code == 0


def test_parse_helpers():
    assert parse_csv_floats("1, 2.5,-3e-2", "--rails", count=3) == [1.0, 2.5, -0.03]
    with pytest.raises(InputError, match="--rails: expected 3"):
        parse_csv_floats("1,2", "--rails", count=3)
    with pytest.raises(InputError, match="'x' is not a number"):
        parse_csv_floats("1,x", "--rails")
    with pytest.raises(InputError, match="finite"):
        parse_csv_floats("nan", "--rails")
    assert parse_key_floats("elbow=-45, xc=0.095", "--pose", ("elbow", "xc")) == {
        "elbow": -45.0,
        "xc": 0.095,
    }
    with pytest.raises(InputError, match="unknown key 'knee'"):
        parse_key_floats("knee=1", "--pose", ("elbow",))
    with pytest.raises(InputError, match="not KEY=VALUE"):
        parse_key_floats("elbow", "--pose", ("elbow",))
    with pytest.raises(InputError, match="given twice"):
        parse_key_floats("elbow=1,elbow=2", "--pose", ("elbow",))


# --- pyproject.toml ---------------------------------------------------------------------------


def _names(requirements: list[str]) -> set[str]:
    return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].lower() for r in requirements}


def _package_dirs(folder: Path, name: str) -> set[str]:
    """Every folder holding Python files under ``folder``, as a dotted package name."""
    found = set()
    for path in [folder, *sorted(p for p in folder.rglob("*") if p.is_dir())]:
        if path.name == "__pycache__" or not any(path.glob("*.py")):
            continue
        rel = path.relative_to(folder).parts
        found.add(".".join((name, *rel)))
    return found


def test_every_package_is_listed(pyproject):
    setuptools = pyproject["tool"]["setuptools"]
    assert setuptools["package-dir"] == {
        "meii_model_cli": "cli",
        "meii_model_cli.commands": "cli/commands",
    }
    listed = set(setuptools["packages"])
    assert "cli" not in listed and not any(p.startswith("cli.") for p in listed)
    on_disk = _package_dirs(ROOT / "meii_model", "meii_model") | _package_dirs(
        ROOT / "cli", "meii_model_cli"
    )
    missing = sorted(on_disk - listed)
    assert not missing, f"add {missing} to [tool.setuptools] packages in pyproject.toml"


def test_installed_entry_point():
    from importlib.metadata import entry_points

    scripts = {ep.name: ep.value for ep in entry_points(group="console_scripts")}
    assert scripts.get("meii-model") == "meii_model_cli.main:main"
