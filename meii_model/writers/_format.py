"""Shared, reproducible number formatting and XML output for every writer."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

#: Magnitudes below this are written as 0 (round-off such as cos(pi/2) = 6e-17).
ZERO_SNAP = 1e-15


def fmt(value: float) -> str:
    """Shortest repr that round-trips the float exactly; -0 and round-off written as 0."""
    x = float(value)
    if abs(x) < ZERO_SNAP:
        return "0"
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


def fmt_vec(values) -> str:
    """Space-separated :func:`fmt` of a vector."""
    return " ".join(fmt(v) for v in np.ravel(values))


#: How the files may refer to meshes (``WriteOptions.mesh_uri``, ``build --mesh-uri``).
MESH_URIS: tuple[str, ...] = ("relative", "package")


@dataclass(frozen=True)
class WriteOptions:
    """How the files refer to meshes.

    ``mesh_uri`` "relative": ``meshes/<file>`` relative to the written file;
    "package": ``package://<package_name>/meshes/<file>``.
    """

    mesh_uri: str = "relative"
    package_name: str = "meii_exo_description"
    mesh_dir: str = "meshes"

    def mesh_path(self, filename: str) -> str:
        if self.mesh_uri == "package":
            return f"package://{self.package_name}/{self.mesh_dir}/{filename}"
        return f"{self.mesh_dir}/{filename}"


def xml_bytes(root: etree._Element) -> bytes:
    """The document of ``root`` (with the comments before it) as pretty-printed UTF-8 XML with
    a declaration: the same element tree always gives the same bytes."""
    return etree.tostring(
        root.getroottree(), pretty_print=True, xml_declaration=True, encoding="UTF-8"
    )


def write_file(out_dir: Path, filename: str, data: bytes) -> list[Path]:
    """Write ``data`` to ``out_dir/filename`` (the folder created if needed); [the path]."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / filename
    path.write_bytes(data)
    return [path]
