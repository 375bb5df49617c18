"""Small parsing helpers shared by the subcommands. They raise InputError (exit code 2)."""

from __future__ import annotations

import math

import click

from meii_model.errors import InputError


class Choice(click.Choice):
    """``click.Choice`` (help and shell completion list the values) whose rejection is the
    project's one-line error: ``--arm 'middle': allowed values are right, left``, exit 2."""

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            name = param.opts[0] if param is not None and param.opts else "value"
            raise InputError(
                f"{name} {value!r}: allowed values are {', '.join(self.choices)}"
            ) from None


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{what}: '{text}' is not a finite number")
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
            raise InputError(f"{name}: '{item}' is not KEY=VALUE")
        if key not in allowed:
            raise InputError(f"{name}: unknown key '{key}'; allowed: {', '.join(allowed)}")
        if key in result:
            raise InputError(f"{name}: key '{key}' given twice")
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
