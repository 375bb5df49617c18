"""Exceptions with a one-line message meant for the user.

The CLI turns these into a single line on stderr and an exit code; ``--debug`` shows the
traceback instead.
"""


class MeiiError(Exception):
    """Base class: a problem the user can act on. ``exit_code`` is what the CLI returns."""

    exit_code = 2


class InputError(MeiiError):
    """Bad input: a key, a value and what is allowed (exit code 2)."""

    exit_code = 2


class SolverError(MeiiError):
    """The RPS mechanism could not be solved for the given pose (exit code 2)."""

    exit_code = 2


class ValidationFailed(MeiiError):
    """A validation check failed (exit code 1)."""

    exit_code = 1


class OutputClosed(MeiiError):
    """Standard output was closed by its reader (``... | head -1``): not an error of the
    input. The CLI stops quietly with exit code 141 = 128 + SIGPIPE, the status a shell
    reports for a Unix tool that a closed pipe stops (``seq``, ``cat``)."""

    exit_code = 141


class StudyFailed(MeiiError):
    """An optimal control study found no answer: the solver failed, or the motors cannot
    follow the motion within their limits (exit code 1)."""

    exit_code = 1


class MissingExtra(MeiiError):
    """An optional engine (opensim, pinocchio, mujoco) is not installed (exit code 2)."""

    exit_code = 2


def require(module: str, extra: str):
    """Import an optional engine lazily, naming the extra that installs it when missing."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(
            f"the '{module}' package is needed here; install it with "
            f"pip install 'meii-model[{extra}]'"
        ) from exc


class Interrupted(BaseException):
    """The process was asked to stop (SIGTERM; SIGINT is ``KeyboardInterrupt``). A
    BaseException, like KeyboardInterrupt, so that no ``except Exception`` keeps working
    through it: every ``finally`` and ``except BaseException`` cleanup runs on the way out,
    as for a failure. ``exit_code`` is 128 + the signal's number, as a shell reports it."""

    def __init__(self, signal_name: str, exit_code: int) -> None:
        super().__init__(f"interrupted by {signal_name}")
        self.signal_name = signal_name
        self.exit_code = exit_code


#: The most characters of one offending value a message shows.
SHOWN_CHARS = 80


def printable(text: str) -> str:
    """``text`` with every character a terminal would act on (ESC, BEL, CR, a bidirectional
    override: anything not printable but the space) written as its Python escape, so that
    a message never moves the cursor, rings or recolours the terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)  # fmt: skip


def shown(value, limit: int = SHOWN_CHARS) -> str:
    """A value as a message shows it: its ``repr`` (a string quoted), non-printable
    characters escaped (:func:`printable`), and cut to ``limit`` characters, saying how
    many more there were: a 900 kB value is one readable line."""
    text = printable(repr(value))
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def cut(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` as a message shows it, unquoted: :func:`printable`, cut to ``limit``
    characters saying how many more there were (for a header, a key, a name)."""
    text = printable(str(text))
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"
