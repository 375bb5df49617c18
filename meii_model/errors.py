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
