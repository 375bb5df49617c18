"""Shared, reproducible number formatting and XML output for every writer."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.params import ZERO_SNAP  # noqa: F401 - the writers' name for it

#: ``--up``: "y" (frame 0 as the paper and OpenSim have it, y up) or "z" (REP-103: the URDF
#: and the MJCF rooted in a frame turned so that +z is up; the .osim stays y-up).
UP_AXES = ("y", "z")
#: With ``--up z``: the root link / MuJoCo world, +z up, x forward (REP-103) ...
Z_UP_ROOT = "world"
#: ... and the link (MJCF body) that carries frame 0 below it, by a fixed joint that turns
#: it by R_X(+90 deg): frame 0's y (up) becomes +z, its x stays x and its z becomes -y.
Z_UP_FRAME0 = "world_y_up"
Z_UP_JOINT = "world_y_up_joint"
Z_UP_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])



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
#: The package of ``--mesh-uri package`` URIs when ``--package-name`` is not given.
DEFAULT_PACKAGE = "meii_exo_description"
#: Where the .osim and the MJCF carry Table 2's wrist rows (``build --wrist-friction``):
#: "exact", about alpha and beta on an auxiliary body welded to the ring (six auxiliary
#: coordinates), or "rails", their per-rail equivalent (the 18 coordinates of Table 6 only;
#: docs/opensim.md measures what it misses).
WRIST_FRICTION: tuple[str, ...] = ("exact", "rails")
EXACT_WRIST_FRICTION = "exact"


@dataclass(frozen=True)
class WriteOptions:
    """How the files refer to meshes, and which way is up.

    ``mesh_uri`` "relative": ``meshes/<file>`` relative to the written file;
    "package": ``package://<package_name>/meshes/<file>`` (a build puts the meshes of each
    arm in ``meshes/<arm>``, so that both arms can live in one package). ``package_name``:
    ``--package-name``, None when not given (then :data:`DEFAULT_PACKAGE` for the URIs, and
    ``meii_exo_<arm>_description`` for the ROS 2 package). ``up``: one of :data:`UP_AXES`.
    ``wrist_friction``: one of :data:`WRIST_FRICTION`.
    """

    mesh_uri: str = "relative"
    package_name: str | None = None
    mesh_dir: str = "meshes"
    up: str = "y"
    wrist_friction: str = EXACT_WRIST_FRICTION

    @property
    def exact_wrist_friction(self) -> bool:
        """The .osim and the MJCF carry the auxiliary wrist body (``physics.wrist_body``)."""
        return self.wrist_friction == EXACT_WRIST_FRICTION

    def frame0_link(self, root: str = "world") -> str:
        """The link (MJCF body) that carries frame 0: the root, or :data:`Z_UP_FRAME0`."""
        return Z_UP_FRAME0 if self.up == "z" else root

    def mesh_path(self, filename: str) -> str:
        if self.mesh_uri == "package":
            return f"package://{self.package_name or DEFAULT_PACKAGE}/{self.mesh_dir}/{filename}"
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
