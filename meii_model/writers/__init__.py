"""Writers: each translates a :class:`meii_model.robot.model.RobotModel` into one file format.

Every format writer module has the same interface::

    FILENAME: str | None                # the file it writes into the build folder (None:
                                        # a folder of its own, the ROS 2 package)
    USES_MESHES: bool                   # whether its file refers to meshes/
    IN_DEFAULT_BUILD: bool = True       # written when --formats is not given
    write(model: RobotModel, out_dir: Path, options: WriteOptions) -> list[Path]

and builds its XML with lxml, formatting numbers with :func:`fmt` and writing with
:func:`xml_bytes` / :func:`write_file`, so that the same model always gives the same bytes.

:data:`FORMATS` is the one registry of formats: its key is the format's name on the command
line (``--formats``) and its role in the manifest's ``files``. A new writer joins the build,
the manifest and validation by adding one entry.

May import ``errors``, ``files``, ``params``, ``kinematics``, ``robot`` and ``dynamics``:
a writer translates the model it is handed and computes no fact of its own.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import ModuleType

from meii_model.errors import InputError
from meii_model.writers import mjcf, moco, osim, ros2, srdf, urdf, xacro
from meii_model.writers._format import (
    MESH_URIS,
    WriteOptions,
    fmt,
    fmt_vec,
    write_file,
    xml_bytes,
)

#: Format name (= role in the manifest's ``files``) -> writer module, in canonical order.
FORMATS: dict[str, ModuleType] = {
    "urdf": urdf, "xacro": xacro, "srdf": srdf, "osim": osim, "moco": moco, "mjcf": mjcf,
    "ros2": ros2,
}  # fmt: skip
ALL_FORMATS: tuple[str, ...] = tuple(FORMATS)
#: What a build writes unless --formats says otherwise: every format but the ROS 2 package
#: (its own folder with a second copy of the URDF, SRDF and meshes; docs/ros.md) and the
#: Moco-ready model (for Moco studies; docs/moco.md).
DEFAULT_FORMATS: tuple[str, ...] = tuple(
    name for name, module in FORMATS.items() if getattr(module, "IN_DEFAULT_BUILD", True)
)
#: Formats whose files refer to meshes: the build writes ``meshes/`` when one is requested.
MESH_FORMATS: frozenset[str] = frozenset(name for name, m in FORMATS.items() if m.USES_MESHES)
#: File name -> role, from the writers' own ``FILENAME``.
FORMAT_FILES: dict[str, str] = {
    module.FILENAME: name for name, module in FORMATS.items() if module.FILENAME is not None
}


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """``"urdf,osim"`` or ``["urdf", "osim"]`` -> the formats in their canonical order."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    names = [item.strip() for item in items if item.strip()]
    if not names:
        raise InputError(f"--formats {formats!r}: empty; allowed: {', '.join(ALL_FORMATS)}")
    unknown = [name for name in names if name not in FORMATS]
    if unknown:
        raise InputError(
            f"--formats: unknown format {unknown[0]!r}; allowed: {', '.join(ALL_FORMATS)}"
        )
    return tuple(name for name in ALL_FORMATS if name in names)


__all__ = [
    "ALL_FORMATS", "DEFAULT_FORMATS", "FORMATS", "FORMAT_FILES", "MESH_FORMATS", "MESH_URIS",
    "WriteOptions", "fmt", "fmt_vec", "parse_formats", "write_file", "xml_bytes",
]  # fmt: skip
