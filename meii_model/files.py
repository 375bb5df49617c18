"""Writing files so that nothing half-written is ever left under the final name."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from meii_model.errors import InputError


def atomic_write(path: str | Path, data: bytes | Iterable[bytes], option: str = "output") -> Path:
    """Write ``data`` (bytes, or an iterable of byte chunks) to ``path`` atomically.

    The bytes go to a uniquely named temporary file beside ``path``, which is renamed into
    place only when complete; on any failure it is removed. An unwritable destination is an
    :class:`InputError` naming ``option`` and the path, not a traceback.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{option} {path}: the folder {path.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            if isinstance(data, bytes | bytearray | memoryview):
                fh.write(data)
            else:
                for chunk in data:
                    fh.write(chunk)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
