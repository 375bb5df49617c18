"""Small parsing helpers shared by the subcommands. They raise InputError (exit code 2)."""

from __future__ import annotations

import contextlib
import math

import click

from meii_model.errors import InputError, shown

#: The most digits a whole-number option may have (a count, a seed).
INTEGER_DIGITS = 20


def _option(param) -> str:
    return param.opts[0] if param is not None and param.opts else "value"


def _ascii_digits(text: str, name: str) -> None:
    """Refuse digits other than ASCII 0-9: Python's ``float`` and ``int`` read full-width
    and Arabic-Indic digits, which a shell script or a person never means as numbers."""
    if not text.isascii():
        why = " (digits must be ASCII 0-9)" if any(c.isdigit() for c in text) else ""
        raise InputError(f"{name} {shown(text)}: not a number{why}")


class Number(click.ParamType):
    """A floating-point option (``float``), in ASCII digits only."""

    name = "float"

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            return value
        text, name = str(value), _option(param)
        _ascii_digits(text, name)
        try:
            return float(text)
        except ValueError:
            raise InputError(f"{name} {shown(text)}: not a number") from None


class Count(click.IntRange):
    """A whole-number option in a range (``click.IntRange``), ASCII digits only, at most
    :data:`INTEGER_DIGITS` of them (``int`` of 5,000 digits raises)."""

    def convert(self, value, param, ctx):
        if isinstance(value, int):
            return super().convert(value, param, ctx)
        text, name = str(value), _option(param)
        _ascii_digits(text, name)
        if len(text.strip().lstrip("+-").lstrip("0")) > INTEGER_DIGITS:
            raise InputError(f"{name} {shown(text, 40)}: not in the range {self._describe_range()}")
        return super().convert(value, param, ctx)


NUMBER = Number()


def summary(text: str, err: bool = False) -> None:
    """A line of a command's summary of work already done (a build in place, a file
    written). If the stream cannot take it (``>/dev/full``), one warning on stderr says so,
    the stream is silenced, and the command's exit code stands: the work is done, only its
    report was lost. A reader that closed the pipe is not warned about."""
    try:
        click.echo(text, err=err)
    except BrokenPipeError:  # its reader is gone, by its own choice: nothing to say
        from meii_model_cli.main import silence_stdout

        if not err:
            silence_stdout()
    except (OSError, ValueError) as exc:
        from meii_model_cli.main import PROG, silence_stdout

        if not err:
            silence_stdout()
        reason = getattr(exc, "strerror", None) or "closed"
        stream = "standard error" if err else "standard output"
        with contextlib.suppress(OSError, ValueError):
            click.echo(f"{PROG}: warning: the summary could not be written to {stream} "
                       f"({reason}); the work itself is done", err=True)  # fmt: skip


class Choice(click.Choice):
    """``click.Choice`` (help and shell completion list the values) whose rejection is the
    project's one-line error: ``--arm 'middle': allowed values are right, left``, exit 2."""

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            raise InputError(
                f"{_option(param)} {shown(value)}: allowed values are {', '.join(self.choices)}"
            ) from None


def _float(text: str, what: str) -> float:
    _ascii_digits(text, what)
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what}: {shown(text)} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{what}: {shown(text)} is not a finite number")
    return value


def parse_csv_floats(text: str, name: str, count: int | None = None) -> list[float]:
    """``"1, 2.5,3"`` -> ``[1.0, 2.5, 3.0]``; ``name`` (e.g. ``--rails``) goes in the message."""
    parts = [p.strip() for p in text.split(",")]
    if parts == [""]:
        parts = []
    if count is not None and len(parts) != count:
        raise InputError(f"{name}: expected {count} comma-separated numbers, got {len(parts)}")
    return [_float(p, name) for p in parts]


def parse_key_floats(text: str, name: str, allowed: tuple[str, ...]) -> dict[str, float]:
    """``"elbow=-45,xc=0.095"`` -> ``{"elbow": -45.0, "xc": 0.095}``; keys must be in allowed."""
    result: dict[str, float] = {}
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"{name}: {shown(item)} is not KEY=VALUE")
        if key not in allowed:
            raise InputError(f"{name}: unknown key {shown(key)}; allowed: {', '.join(allowed)}")
        if key in result:
            raise InputError(f"{name}: key {shown(key)} given twice")
        result[key] = _float(value.strip(), f"{name} {key}")
    return result


def output_file(path, option: str, suffix: str | None = None):
    """Check a file to write: its folder exists (nothing is created silently) and, when
    ``suffix`` is given, its name ends with it."""
    from pathlib import Path

    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{option} {path}: the folder {path.parent} does not exist")
    if suffix is not None and path.suffix.lower() != suffix:
        raise InputError(f"{option} {path}: expected a {suffix} file name")
    return path


def output_folder(path, option: str):
    """Check a folder to write into: no part of its path is an existing file."""
    from pathlib import Path

    path = Path(path)
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            raise InputError(f"{option} {path}: {part} is a file, not a folder")
    return path
