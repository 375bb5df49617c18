"""Reproducible release archive of built models.

``make_artifacts([build/right, build/left], dist, "0.1.0")`` writes
``dist/meii-model-models-0.1.0.tar.gz`` holding ``meii-model-models-0.1.0/<arm>/...`` (arm =
the build folder's name) plus ``meii-model-models-0.1.0/SHA256SUMS`` over every file in it, and
``dist/SHA256SUMS`` with the tarball's own checksum. The same inputs give the same bytes:
entries are sorted, times fixed (``SOURCE_DATE_EPOCH`` if set, else 0), owners 0/"" and
modes 0o644 / 0o755, and the gzip header has neither time nor file name.

Command line: ``python -m meii_model.commands.release --version-from-package --out dist build/right
build/left``.
"""

from __future__ import annotations

import gzip
import hashlib
import io
import os
import re
import sys
import tarfile
from pathlib import Path

from meii_model.errors import InputError, MeiiError
from meii_model.files.output import atomic_write

PREFIX = "meii-model-models"
SUMS = "SHA256SUMS"
_VERSION_RE = re.compile(r"^[0-9A-Za-z][0-9A-Za-z.+_-]*$")


def _source_date_epoch() -> int:
    raw = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if not raw:
        return 0
    try:
        value = int(raw)
    except ValueError:
        raise InputError(f"SOURCE_DATE_EPOCH: '{raw}' is not a whole number of seconds") from None
    if value < 0:
        raise InputError(f"SOURCE_DATE_EPOCH: {value} is negative")
    return value


def _collect(build_dirs: list[Path]) -> tuple[list[str], dict[str, bytes]]:
    """Directory names and file contents, keyed by path relative to the top folder."""
    if not build_dirs:
        raise InputError("build dirs: none given; pass at least one build folder")
    dirs: list[str] = []
    files: dict[str, bytes] = {}
    seen: dict[str, Path] = {}
    for build_dir in build_dirs:
        build_dir = Path(build_dir)
        if not build_dir.is_dir():
            raise InputError(f"build dir '{build_dir}': not found or not a folder")
        arm = build_dir.resolve().name
        if arm == SUMS:
            raise InputError(f"build dir '{build_dir}': the name {SUMS} is reserved")
        if arm in seen:
            raise InputError(
                f"build dir '{build_dir}': same name '{arm}' as '{seen[arm]}'; names must differ"
            )
        seen[arm] = build_dir
        dirs.append(arm)
        count = 0
        for path in sorted(build_dir.rglob("*")):
            rel = f"{arm}/{path.relative_to(build_dir).as_posix()}"
            if path.is_symlink():  # packing it would read (and publish) a file elsewhere
                raise InputError(f"build dir '{build_dir}': '{path}' is a symbolic link; "
                                 "a release holds the build's own files only")  # fmt: skip
            if path.is_dir():
                dirs.append(rel)
            elif path.is_file():
                files[rel] = path.read_bytes()
                count += 1
            else:
                raise InputError(f"build dir '{build_dir}': '{path}' is neither file nor folder")
        if count == 0:
            raise InputError(f"build dir '{build_dir}': holds no files; run meii-model build")
    return dirs, files


def _sums(files: dict[str, bytes]) -> bytes:
    """``sha256sum``-style lines (``sha256sum -c SHA256SUMS`` checks them), sorted by path."""
    lines = [f"{hashlib.sha256(files[n]).hexdigest()}  {n}\n" for n in sorted(files)]
    return "".join(lines).encode()


def _tar_bytes(top: str, dirs: list[str], files: dict[str, bytes], mtime: int) -> bytes:
    entries: list[tuple[str, bytes | None]] = [(top, None)]
    entries += [(f"{top}/{d}", None) for d in dirs]
    entries += [(f"{top}/{name}", data) for name, data in files.items()]
    entries.sort(key=lambda entry: entry[0])

    raw = io.BytesIO()
    with tarfile.open(fileobj=raw, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for name, data in entries:
            info = tarfile.TarInfo(name)
            info.mtime = mtime
            info.uid = info.gid = 0
            info.uname = info.gname = ""
            if data is None:
                info.type = tarfile.DIRTYPE
                info.mode = 0o755
                tar.addfile(info)
            else:
                info.type = tarfile.REGTYPE
                info.mode = 0o644
                info.size = len(data)
                tar.addfile(info, io.BytesIO(data))
    return raw.getvalue()


def _gzip(data: bytes) -> bytes:
    out = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=out, mtime=0, compresslevel=9) as gz:
        gz.write(data)
    return out.getvalue()


def _inputs(build_dirs) -> list[Path]:
    """The packed files: the archive must not be written over one of them."""
    return [p for d in build_dirs for p in Path(d).rglob("*") if p.is_file()]


def make_artifacts(build_dirs: list[Path], out_dir: Path, version: str) -> Path:
    """Write the release tarball and ``SHA256SUMS`` into ``out_dir``; return the tarball."""
    if not _VERSION_RE.match(version or ""):
        raise InputError(f"version: '{version}' is not allowed; use letters, digits and . + _ -")
    mtime = _source_date_epoch()
    dirs, files = _collect([Path(d) for d in build_dirs])
    files[SUMS] = _sums(files)

    top = f"{PREFIX}-{version}"
    tarball = _gzip(_tar_bytes(top, dirs, files, mtime))

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"out dir '{out_dir}': exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{top}.tar.gz"
    inputs = _inputs(build_dirs)
    atomic_write(path, tarball, "--out", inputs=inputs)
    sums = f"{hashlib.sha256(tarball).hexdigest()}  {path.name}\n"
    atomic_write(out_dir / SUMS, sums.encode(), "--out", inputs=inputs)
    return path


def main(argv: list[str] | None = None) -> None:
    """The command line of the release archives.

    ``python -m meii_model.commands.release [--version V | --version-from-package] --out DIR DIRS``
    """
    import click

    from meii_model import __version__

    @click.command(name="python -m meii_model.commands.release")
    @click.option("--version", "version", metavar="V", help="Version in the archive's name.")
    @click.option(
        "--version-from-package", is_flag=True, help="Use meii_model.__version__ as version."
    )
    @click.option(
        "--out", "out_dir", default="dist", show_default=True, type=click.Path(path_type=Path)
    )
    @click.argument("build_dirs", nargs=-1, required=True, type=click.Path(path_type=Path))
    def command(
        version: str | None, version_from_package: bool, out_dir: Path, build_dirs: tuple[Path]
    ) -> None:
        """Pack built model folders into a reproducible tar.gz plus SHA256SUMS."""
        try:
            if version_from_package == (version is not None):
                raise InputError("version: give exactly one of --version V, --version-from-package")
            path = make_artifacts(list(build_dirs), out_dir, version or __version__)
        except MeiiError as exc:
            click.echo(f"meii-model: error: {exc}", err=True)
            sys.exit(exc.exit_code)
        click.echo(str(path))
        click.echo(str(path.with_name(SUMS)))

    command.main(args=argv, prog_name="python -m meii_model.commands.release")


if __name__ == "__main__":
    main()
