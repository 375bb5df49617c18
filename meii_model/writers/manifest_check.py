"""What every reader of a build folder may rely on in its ``manifest.json``, checked once.

:func:`read_manifest_file` reads the file safely (a regular file inside the folder, not a
symbolic link, at most :data:`MANIFEST_LIMIT` bytes, JSON nested at most
:data:`MAX_DEPTH` deep) and :func:`check_structure` refuses, with one line naming the key, the
value and what is allowed, a manifest no version of this tool could have written: a newer
format version, an unknown arm, ``files`` that is not an object of ``{"path", "sha256"}``
entries or whose paths leave the folder, coordinates whose ranges are inverted, not finite
or absurd. Values that are plausible but wrong (a range moved by 0.01) are left to
``meii-model validate``, which compares them with the model.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path, PurePosixPath

from meii_model import __version__
from meii_model.errors import InputError, printable, shown
from meii_model.files.reading import MAX_DIGITS, describe, read_regular

MANIFEST_NAME = "manifest.json"
#: A manifest is about 60 kB; anything much larger is not one this tool wrote.
MANIFEST_LIMIT = 16 << 20
#: The manifest's JSON is 5 levels deep; deeper input is refused before it is parsed.
MAX_DEPTH = 64
#: |bounds| of a coordinate (rad or m): the widest range of the model is +-pi rad.
MAX_MAGNITUDE = 1.0e3
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
_VERSION = re.compile(r"^(\d+)\.(\d+)\.(\d+)(?:[.+-].*)?$")


def _where(path, key: str) -> str:
    return f"{path}: {key}"


def _depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` outside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > MAX_DEPTH:
                    return deepest
        elif char in "]}":
            depth -= 1
    return deepest


def loads_bounded(text: str, where: str):
    """JSON text to Python values, refusing nesting deeper than :data:`MAX_DEPTH` and a number
    of more than :data:`~meii_model.files.reading.MAX_DIGITS` digits (a 5,000-digit integer
    would raise in ``int``, a 400-digit one in ``float``; no value of a manifest needs 18)."""
    # a cheap pre-check on the brackets: json.loads would recurse once per level
    if text.count("[") + text.count("{") > MAX_DEPTH and _depth(text) > MAX_DEPTH:
        raise InputError(f"{where}: JSON nested deeper than {MAX_DEPTH} levels")
    def constant(name: str):
        raise InputError(f"{where}: {name} is not a JSON number (a manifest holds finite "
                         "numbers only)")  # fmt: skip

    def number(kind):
        def parse(digits: str):
            if len(digits) > MAX_DIGITS:
                raise InputError(f"{where}: the number {shown(digits, 40)} has {len(digits)} "
                                 f"characters; at most {MAX_DIGITS} (a double needs 17 digits)")
            value = kind(digits)
            if not math.isfinite(value):
                constant(digits)
            return value

        return parse

    try:
        return json.loads(text, parse_constant=constant, parse_int=number(int),
                          parse_float=number(float))  # fmt: skip
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{where}: JSON nested too deeply") from None


def read_manifest_file(directory: Path) -> dict:
    """The parsed ``manifest.json`` of ``directory`` (InputError: see the module docstring)."""
    path = Path(directory) / MANIFEST_NAME
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        raise InputError(
            f"{path}: no manifest; is {directory} a folder made by meii-model build?"
        ) from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.strerror})") from None
    if stat.S_ISLNK(info.st_mode):
        raise InputError(f"{path}: is a symbolic link; a build's files are read only from "
                         "inside its folder")  # fmt: skip
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else describe(info.st_mode)
        raise InputError(f"{path}: is {kind}; expected the build's manifest file")
    if info.st_size > MANIFEST_LIMIT:
        raise InputError(f"{path}: {info.st_size} bytes; a manifest is at most "
                         f"{MANIFEST_LIMIT} bytes")  # fmt: skip
    raw = read_regular(path, str(path), limit=MANIFEST_LIMIT, follow=False)  # the same file
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (not UTF-8: {exc.reason})") from None
    data = loads_bounded(text, str(path))
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def check_relative_path(path, key: str, value) -> str:
    """A file path of the manifest: relative, inside the folder, no ``..`` (posix)."""
    if not isinstance(value, str) or not value:
        raise InputError(f"{_where(path, key)} = {shown(value)}: expected a relative file path")
    pure = PurePosixPath(value)
    if pure.is_absolute() or "\\" in value or ".." in pure.parts or value.startswith("~"):
        raise InputError(f"{_where(path, key)} = {shown(value)}: outside the build folder; "
                         "allowed: a relative path inside it, without '..'")  # fmt: skip
    if "\0" in value:
        raise InputError(f"{_where(path, key)} = {shown(value)}: not a file name")
    return value


def _check_version(path, value) -> None:
    match = _VERSION.match(value) if isinstance(value, str) else None
    ours = _VERSION.match(__version__)
    if match is None:
        raise InputError(f"{_where(path, 'version')} = {shown(value)}: expected a version "
                         f"like {__version__!r}")  # fmt: skip
    theirs = tuple(int(g) for g in match.groups())
    mine = tuple(int(g) for g in ours.groups()) if ours else theirs
    if theirs[0] != mine[0] or theirs[:2] > mine[:2]:
        raise InputError(f"{_where(path, 'version')} = {shown(value)}: written by another "
                         f"meii-model (this is {__version__}; it reads builds of "
                         f"{mine[0]}.0 .. {mine[0]}.{mine[1]})")  # fmt: skip


def _finite(value) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float)
            and math.isfinite(value))  # fmt: skip


def _check_files(path, files) -> None:
    if not isinstance(files, dict):
        raise InputError(f"{_where(path, 'files')}: is a {type(files).__name__}; expected an "
                         'object role -> {"path", "sha256"}')  # fmt: skip
    for role, entry in files.items():
        key = f"files.{role}"
        if not isinstance(entry, dict):
            raise InputError(f"{_where(path, key)} = {shown(entry)}: expected "
                             '{"path": ..., "sha256": ...}')  # fmt: skip
        if "path" not in entry:
            raise InputError(f"{_where(path, key)}: no 'path'; each file entry has "
                             "'path' and 'sha256'")  # fmt: skip
        check_relative_path(path, f"{key}.path", entry["path"])
        digest = entry.get("sha256")
        if not isinstance(digest, str) or not _SHA256.match(digest):
            raise InputError(f"{_where(path, key)}.sha256 = {shown(digest)}: expected 64 "
                             "lower-case hexadecimal digits")  # fmt: skip


def _check_coordinates(path, coordinates) -> None:
    if not isinstance(coordinates, list):
        raise InputError(f"{_where(path, 'coordinates')}: is a {type(coordinates).__name__}; "
                         "expected a list of q1..q18")  # fmt: skip
    for k, entry in enumerate(coordinates):
        if not isinstance(entry, dict):
            raise InputError(f"{_where(path, f'coordinates[{k}]')} = {shown(entry)}: expected an "
                             "object")  # fmt: skip
        name = printable(f"coordinate q{entry.get('q', k + 1)} {entry.get('name', '?')}")[:120]
        bounds = entry.get("range")
        if (not isinstance(bounds, list) or len(bounds) != 2
                or not all(_finite(v) for v in bounds)):  # fmt: skip
            raise InputError(f"{_where(path, name)}.range = {shown(bounds)}: expected [lower, "
                             "upper], two finite numbers")  # fmt: skip
        lower, upper = bounds
        if lower > upper:
            raise InputError(f"{_where(path, name)}.range = {shown(bounds)}: inverted; expected "
                             "lower <= upper")  # fmt: skip
        if max(abs(lower), abs(upper)) > MAX_MAGNITUDE:
            raise InputError(f"{_where(path, name)}.range = {shown(bounds)}: beyond +-"
                             f"{MAX_MAGNITUDE:g} (rad or m)")  # fmt: skip
        default = entry.get("default")
        if not _finite(default) or abs(default) > MAX_MAGNITUDE:
            raise InputError(f"{_where(path, name)}.default = {shown(default)}: expected a finite "
                             f"number within +-{MAX_MAGNITUDE:g}")  # fmt: skip


def check_structure(data: dict, path) -> None:
    """Refuse a manifest no version of this tool could have written (module docstring)."""
    from meii_model.robot.model import ARMS

    _check_version(path, data.get("version"))
    arm = data.get("arm")
    if arm not in ARMS:
        raise InputError(f"{_where(path, 'arm')} = {arm!r}: allowed values are "
                         f"{', '.join(ARMS)}")  # fmt: skip
    _check_files(path, data.get("files"))
    _check_coordinates(path, data.get("coordinates"))
    subject = data.get("subject")
    if isinstance(subject, dict):
        for key, value in subject.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise InputError(f"{_where(path, f'subject.{key}')} = {value}: expected a "
                                 "finite number")  # fmt: skip
    for key, kind in (("frames", dict), ("subject", dict), ("xacro_args", dict),
                      ("closures", list), ("parameters", dict)):  # fmt: skip
        if key in data and not isinstance(data[key], kind):
            raise InputError(f"{_where(path, key)}: is a {type(data[key]).__name__}; expected "
                             f"{'an object' if kind is dict else 'a list'}")  # fmt: skip


def inside(directory: Path, relative: str, what: str) -> Path:
    """``directory / relative``, refused (InputError) when any part of it below
    ``directory`` is a symbolic link or when it leaves ``directory``: a build's files are
    read from inside its folder only. A path that does not exist is returned as is."""
    check_relative_path(Path(directory) / MANIFEST_NAME, what, relative)
    current = Path(directory)
    for part in PurePosixPath(relative).parts:
        current = current / part
        try:
            info = os.lstat(current)
        except FileNotFoundError:
            return Path(directory) / relative
        except OSError as exc:
            raise InputError(f"{current}: cannot read it ({exc.strerror})") from None
        if stat.S_ISLNK(info.st_mode):
            raise InputError(f"{current}: is a symbolic link ({what}); a build's files are "
                             "read only from inside its folder")  # fmt: skip
    return current


__all__ = [
    "MANIFEST_LIMIT", "MAX_DEPTH", "check_relative_path", "check_structure", "inside",
    "loads_bounded", "read_manifest_file",
]  # fmt: skip
