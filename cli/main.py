"""Entry point of the ``meii-model`` command.

Subcommands live one per module in ``cli/commands/<name>.py`` (imported as
``meii_model_cli.commands.<name>``), each exposing a click command named ``command``. They are
imported lazily, when a command is run or its help shown; every name in ``COMMANDS`` has its
module (a missing one is an error of the installation, not hidden).

A :class:`meii_model.errors.MeiiError` raised by a subcommand becomes one line
``meii-model: error: <message>`` on stderr and the exit code ``exc.exit_code``; with
``--debug`` (or ``MEII_MODEL_DEBUG=1``) the traceback is printed instead, with the same code.
"""

from __future__ import annotations

import importlib
import sys
import traceback
import warnings
from collections.abc import Sequence

import click

from meii_model import __version__
from meii_model.errors import MeiiError

PROG = "meii-model"
COMMANDS = ("build", "validate", "solve", "meshes", "render", "motion", "couple", "dynamics",
            "moco")
_PACKAGE = "meii_model_cli.commands"


def _module_name(name: str) -> str:
    return f"{_PACKAGE}.{name}"


def one_line(exc: BaseException | str) -> str:
    """The exception's message on a single line (the class name when it has none)."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


#: Failures of the environment, not of the code: one line too (a full disk, a file that
#: cannot be read, an input too deep or too large to hold).
_ONE_LINE = (OSError, MemoryError, RecursionError)


def _message(exc: BaseException) -> str:
    if isinstance(exc, MeiiError):
        return one_line(exc)
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror or one_line(exc)}"
    if isinstance(exc, MemoryError):
        return "out of memory: the input is too large for this machine"
    return "the input is nested too deeply to read"


class LazyGroup(click.Group):
    """A group that imports ``meii_model_cli.commands.<name>`` only when it is needed.

    Commands added with ``add_command`` (e.g. by tests) are listed after the lazy ones.
    """

    def list_commands(self, ctx: click.Context) -> list[str]:
        lazy = list(COMMANDS)
        extra = sorted(name for name in super().list_commands(ctx) if name not in lazy)
        return lazy + extra

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        eager = super().get_command(ctx, cmd_name)
        if eager is not None:
            return eager
        if cmd_name not in COMMANDS:
            return None
        module = importlib.import_module(_module_name(cmd_name))
        command = getattr(module, "command", None)
        if not isinstance(command, click.Command):
            raise RuntimeError(f"{module.__name__} has no click command named 'command'")
        return command

    def invoke(self, ctx: click.Context):
        debug = bool(ctx.params.get("debug"))
        try:
            if debug:
                return super().invoke(ctx)
            with warnings.catch_warnings():
                # NaN input is reported by the checks, once: numpy's warnings are noise.
                warnings.simplefilter("ignore", RuntimeWarning)
                return super().invoke(ctx)
        except click.exceptions.ClickException:
            raise
        except (MeiiError, *_ONE_LINE) as exc:
            if debug:
                click.echo(traceback.format_exc(), err=True, nl=False)
            else:
                click.echo(f"{PROG}: error: {_message(exc)}", err=True)
            ctx.exit(getattr(exc, "exit_code", 2) if isinstance(exc, MeiiError) else 2)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """Click's own errors (a usage error, a bad option value) as one line in the
        project's format, exit code 2, instead of click's usage block."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            result = super().main(args, prog_name, complete_var, False, **extra)
        except click.exceptions.Abort:
            click.echo(f"{PROG}: error: aborted", err=True)
            sys.exit(1)
        except click.exceptions.ClickException as exc:
            click.echo(f"{PROG}: error: {one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        sys.exit(result if isinstance(result, int) else 0)


@click.group(
    name=PROG,
    cls=LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"]},
)
@click.version_option(__version__, "--version", prog_name=PROG, message="%(prog)s %(version)s")
@click.option(
    "--debug",
    is_flag=True,
    envvar="MEII_MODEL_DEBUG",
    help="Show the full traceback of an error instead of a one-line message.",
)
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Build, validate and use the model of the MAHI Exo-II exoskeleton.

    Units are SI (metres, kilograms, seconds, radians); angles are in degrees only where
    an option's name or value placeholder says so (e.g. --alpha DEG).
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point; exits with the command's exit code."""
    cli.main(args=None if argv is None else list(argv), prog_name=PROG)


if __name__ == "__main__":
    main()
