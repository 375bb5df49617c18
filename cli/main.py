"""Entry point of the ``meii-model`` command.

Subcommands live one per module in ``cli/commands/<name>.py`` (imported as
``meii_model_cli.commands.<name>``), each exposing a click command named ``command``. They are
imported lazily, when a command is run or its help shown; every name in ``COMMANDS`` has its
module (a missing one is an error of the installation, not hidden).

A :class:`meii_model.errors.MeiiError` raised by a subcommand becomes one line
``meii-model: error: <message>`` on stderr and the exit code ``exc.exit_code``; with
``--debug`` (or ``MEII_MODEL_DEBUG=1``) the traceback is printed instead, with the same code.
Every message is one line of at most :data:`MESSAGE_LIMIT` characters, its non-printable
characters escaped (a value from a file cannot ring, recolour or move the terminal).
``meii-model`` alone prints the help, as ``--help`` does (exit code 0).

SIGTERM, like SIGINT, stops a command as a failure does: it raises
:class:`meii_model.errors.Interrupted` (``KeyboardInterrupt`` for SIGINT) in the main thread,
so every cleanup runs (the lock released and removed, temporary files and work folders
deleted), and the exit code is 128 + the signal's number (143, 130).

Standard output closed by its reader (``meii-model solve ... --output - | head -1``) stops
the command quietly with exit code 141 (128 + SIGPIPE), as a shell reports for Unix tools.
Standard output that cannot be written otherwise (``>/dev/full``): where it holds the
command's product (``--version``, ``solve`` without ``--output``, ``-o -``) that is an error
(exit 2, one line); where it holds only the summary of work already done (a build in place,
a file written: :func:`meii_model_cli.commands._common.summary`), a one-line warning says so
and the command's own exit code stands.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Sequence

import click

from meii_model import __version__
from meii_model.errors import Interrupted, MeiiError, OutputClosed, printable

PROG = "meii-model"
COMMANDS = ("build", "validate", "solve", "meshes", "render", "motion", "couple", "dynamics",
            "example", "moco")  # fmt: skip
_PACKAGE = "meii_model_cli.commands"


def _module_name(name: str) -> str:
    return f"{_PACKAGE}.{name}"


#: The longest message printed: a longer one keeps its start and its end (where the allowed
#: values are said), the middle cut.
MESSAGE_LIMIT = 600


def one_line(exc: BaseException | str) -> str:
    """The exception's message on a single line (the class name when it has none), its
    non-printable characters escaped, at most :data:`MESSAGE_LIMIT` characters."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    text = printable(text) or type(exc).__name__
    if len(text) > MESSAGE_LIMIT:
        keep = MESSAGE_LIMIT // 2 - 20
        text = f"{text[:keep]} [... {len(text) - 2 * keep} characters ...] {text[-keep:]}"
    return text


#: Failures of the environment, not of the code: one line too (a full disk, a file that
#: cannot be read, an input too deep or too large to hold).
_ONE_LINE = (OSError, MemoryError, RecursionError)


def _close_stdout_quietly() -> int:
    """Point standard output at /dev/null (the reader is gone: nothing more can reach it, and
    the interpreter's last flush must not complain); the exit code, 141 = 128 + SIGPIPE."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return OutputClosed.exit_code  # not a real file (click's test runner)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)
    return OutputClosed.exit_code


def _message(exc: BaseException) -> str:
    if isinstance(exc, MeiiError):
        return one_line(exc)
    if isinstance(exc, OSError):
        if _stream_error(exc):
            return f"cannot write to standard output ({exc.strerror or one_line(exc)})"
        where = f"{exc.filename}: " if exc.filename else ""
        return one_line(f"{where}{exc.strerror or one_line(exc)}")
    if isinstance(exc, MemoryError):
        return "out of memory: the input is too large for this machine"
    return "the input is nested too deeply to read"


#: Errors of a write to a stream rather than to a named file (every file write of the tool
#: names its file: meii_model.files.output turns its OSErrors into one-line InputErrors).
_STREAM_ERRORS = frozenset({errno.ENOSPC, errno.EPIPE, errno.EIO, errno.EDQUOT, errno.EFBIG,
                            errno.EBADF})  # fmt: skip


def _stream_error(exc: BaseException) -> bool:
    """Whether ``exc`` is a failed write to standard output."""
    return isinstance(exc, OSError) and exc.filename is None and (
        exc.errno in _STREAM_ERRORS or stdout_broken())  # fmt: skip


def stdout_broken() -> bool:
    """Whether standard output refuses what it holds (a full disk, a closed pipe)."""
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        return True
    return False


def silence_stdout() -> None:
    """Send what standard output still holds, and all it is given later, nowhere: so that
    neither a later write nor the interpreter's final flush raises again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, sys.stdout.fileno())  # the real descriptor: flushes then succeed
        finally:
            os.close(devnull)
        return
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - no descriptor (an in-process runner)


def _on_sigterm(signum, frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the cleanup is not interrupted again
    raise Interrupted("SIGTERM", 128 + signal.SIGTERM)


@contextlib.contextmanager
def signals_as_failures():
    """SIGTERM raises :class:`Interrupted` in the main thread while a command runs (the
    previous handler restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _fail(message: str, code: int) -> None:
    with contextlib.suppress(OSError, ValueError):
        click.echo(f"{PROG}: error: {message}", err=True)
    sys.exit(code)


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
        except (OutputClosed, BrokenPipeError):
            ctx.exit(_close_stdout_quietly())
        except (MeiiError, *_ONE_LINE) as exc:
            message = _message(exc)
            if isinstance(exc, OSError) and message.startswith("cannot write to standard output"):
                silence_stdout()
            if debug:
                click.echo(traceback.format_exc(), err=True, nl=False)
            else:
                click.echo(f"{PROG}: error: {message}", err=True)
            ctx.exit(getattr(exc, "exit_code", 2) if isinstance(exc, MeiiError) else 2)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """Click's own errors (a usage error, a bad option value) as one line in the
        project's format, exit code 2, instead of click's usage block."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            with signals_as_failures():
                result = super().main(args, prog_name, complete_var, False, **extra)
        except click.exceptions.NoArgsIsHelpError as exc:  # the bare command: its help
            try:
                click.echo(exc.ctx.get_help())
            except BrokenPipeError:
                sys.exit(_close_stdout_quietly())
            sys.exit(0)
        except BrokenPipeError:  # the help or a summary line, to a closed pipe
            sys.exit(_close_stdout_quietly())
        except click.exceptions.Abort as exc:
            if isinstance(exc.__cause__, KeyboardInterrupt):
                _fail("interrupted by SIGINT", 128 + signal.SIGINT)
            _fail("aborted", 1)
        except Interrupted as exc:
            _fail(str(exc), exc.exit_code)
        except click.exceptions.ClickException as exc:
            _fail(one_line(exc.format_message()), exc.exit_code)
        except OSError as exc:  # raised while parsing: --version or --help to a full stdout
            if exc.errno == errno.EPIPE:
                sys.exit(_close_stdout_quietly())
            if _stream_error(exc):
                silence_stdout()
            _fail(_message(exc), 2)
        try:
            sys.stdout.flush()
        except BrokenPipeError:  # its reader took what it wanted and left
            sys.exit(_close_stdout_quietly())
        except (OSError, ValueError):
            pass
        if stdout_broken():  # what the command printed as its product did not all get out
            silence_stdout()
            _fail("cannot write to standard output (what it printed was lost)", 2)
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
