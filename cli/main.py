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
import traceback
from collections.abc import Sequence

import click

from meii_model import __version__
from meii_model.errors import MeiiError

PROG = "meii-model"
COMMANDS = ("build", "validate", "solve", "meshes", "render", "motion", "couple")
_PACKAGE = "meii_model_cli.commands"


def _module_name(name: str) -> str:
    return f"{_PACKAGE}.{name}"


def one_line(exc: BaseException) -> str:
    """The exception's message on a single line (the class name when it has none)."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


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
        try:
            return super().invoke(ctx)
        except MeiiError as exc:
            if ctx.params.get("debug"):
                click.echo(traceback.format_exc(), err=True, nl=False)
            else:
                click.echo(f"{PROG}: error: {one_line(exc)}", err=True)
            ctx.exit(exc.exit_code)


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
