"""yourdfpy: forward kinematics of a URDF file, the reference URDF parser of the validation.

``load(path)`` parses the file with yourdfpy; ``link_poses(q)`` sets the 18 joints by name
(``update_cfg``) and composes yourdfpy's joint transforms from the root link (its scene
graph's edges; ``get_transform`` would drop motions below 1e-8, see ``link_poses``).
Meshes are loaded only when every referenced mesh file exists (or when asked to), so a URDF
written without its meshes can still be checked.

Mesh references resolve like the writers write them (``WriteOptions``): relative to the
URDF's folder, or ``package://<name>/<rest>`` as ``<urdf folder>/<rest>`` (the build folder
is the package root).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from meii_model.engines._common import SAFE_PARSER
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q

NAME = "yourdfpy"
_DETOUR = 1.0


def resolve_mesh(uri: str, base_dir: Path) -> Path:
    """The file a mesh reference of a written URDF points to."""
    if uri.startswith("package://"):
        _package, _, rest = uri[len("package://") :].partition("/")
        return Path(base_dir) / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    return Path(base_dir) / uri


def mesh_references(root: etree._Element) -> list[str]:
    """Every ``<mesh filename>`` of a URDF element tree, in document order."""
    return [el.get("filename") for el in root.iter("mesh")]


def _mesh_handler(base_dir: Path):
    return lambda fname: str(resolve_mesh(fname, base_dir))


def check_meshes(root: etree._Element, base_dir: Path, source: str) -> None:
    """Raise InputError naming the first missing mesh file."""
    for uri in mesh_references(root):
        if not resolve_mesh(uri, base_dir).is_file():
            raise InputError(
                f"{source}: mesh {uri!r} not found (looked for {resolve_mesh(uri, base_dir)});"
                " run meii-model meshes or load without meshes"
            )


@dataclass(frozen=True, eq=False)
class YourdfpyEngine:
    """A parsed URDF; ``link_poses`` is its forward kinematics."""

    urdf: yourdfpy.URDF
    name: str = NAME

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.urdf.link_map)

    def _set(self, row: np.ndarray) -> None:
        self.urdf.update_cfg(dict(zip(COORDINATE_NAMES, map(float, row), strict=True)))

    def _tree(self) -> list[tuple[str, str]]:
        """(parent, child) of every joint, parents first (breadth-first from the root)."""
        children: dict[str, list[str]] = {}
        for joint in self.urdf.robot.joints:
            children.setdefault(joint.parent, []).append(joint.child)
        order, queue = [], [self.urdf.base_link]
        while queue:
            parent = queue.pop(0)
            for child in children.get(parent, []):
                order.append((parent, child))
                queue.append(child)
        return order

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every link at coordinates q (N, 18), q1..q18."""
        q = as_q(q)
        missing = sorted(set(COORDINATE_NAMES) - set(self.urdf.actuated_joint_names))
        if missing:
            raise ValueError(f"{self.name}: the URDF has no joint named {', '.join(missing)}")
        tree = self._tree()
        edges = self.urdf.scene.graph.transforms.edge_data
        out = {link: np.empty((q.shape[0], 4, 4)) for link in self.link_names}
        out[self.urdf.base_link][:] = np.eye(4)
        for k, row in enumerate(q):
            # trimesh's scene graph keeps an edge whose new matrix is within 1e-8 of the old
            # one (EnforcedForest.add_edge): step 1 (rad or m) away first, so every joint of
            # this configuration is written however close it is to the previous one.
            self._set(row + _DETOUR)
            self._set(row)
            # Compose yourdfpy's joint transforms here: get_transform drops edges within 1e-8
            # of the identity (SceneGraph.get), i.e. any motion smaller than 10 nm or nrad.
            for parent, child in tree:
                out[child][k] = out[parent][k] @ edges[(parent, child)]["matrix"]
        return out


def _parse(source, base_dir: Path, meshes: bool) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(
        source,
        build_scene_graph=True,
        load_meshes=meshes,
        build_collision_scene_graph=meshes,
        load_collision_meshes=meshes,
        filename_handler=_mesh_handler(base_dir),
        mesh_dir=str(base_dir),
    )


def from_bytes(
    data: bytes, base_dir: Path, meshes: bool = False, source: str = "URDF"
) -> YourdfpyEngine:
    """An engine for URDF text (e.g. a xacro expansion) whose meshes resolve from base_dir.

    ``meshes``: True loads them (an InputError names the first missing one), False skips
    them.
    """
    base_dir = Path(base_dir)
    root = etree.fromstring(data, SAFE_PARSER)
    if meshes:
        check_meshes(root, base_dir, source)
    return YourdfpyEngine(_parse(io.BytesIO(data), base_dir, meshes))


def load(path: Path, meshes: bool = False) -> YourdfpyEngine:
    """Parse a URDF file with yourdfpy (meshes: see :func:`from_bytes`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"URDF {path}: no such file")
    return from_bytes(path.read_bytes(), path.parent, meshes, source=f"URDF {path}")
