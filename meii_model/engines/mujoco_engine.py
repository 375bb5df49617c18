"""MuJoCo: forward kinematics of a URDF file through MuJoCo's own URDF import.

The written URDF carries ``<mujoco><compiler fusestatic="false" inertiafromgeom="false"/>``
so every link stays a MuJoCo body (the ring and the closure frames hang on fixed joints) and
massless links stay massless. MuJoCo refuses massless *moving* links (the cart and bearing
helpers, frames 1 and 2: "mass and inertia of moving bodies must be larger than mjMINVAL");
the same element sets ``boundmass``/``boundinertia`` (:data:`MASS_BOUNDS`, MuJoCo's
documented remedy for URDF dummy links) far below every mass of Section 4, so the file loads
in MuJoCo as written (docs/urdf.md).

Meshes are used when every referenced file exists, with absolute paths (MuJoCo's URDF import
would otherwise keep only each file's name); otherwise visual and collision elements are
dropped before compiling. ``link_poses`` writes qpos through ``jnt_qposadr`` by joint name,
runs ``mj_kinematics`` and reads ``xpos``/``xmat`` of every body.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines.yourdfpy_engine import check_meshes, meshes_present, resolve_mesh
from meii_model.errors import InputError, require
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q
from meii_model.writers.urdf import MUJOCO_COMPILER

NAME = "mujoco"

#: Lower bounds MuJoCo puts on every body's mass (kg) and principal inertia (kg m^2): only the
#: massless links reach them (the smallest Section 4 values are 0.0599 kg and ~9e-6 kg m^2).
MASS_BOUNDS = {key: MUJOCO_COMPILER[key] for key in ("boundmass", "boundinertia")}


def _mujoco():
    return require("mujoco", "test")


@dataclass(frozen=True, eq=False)
class MujocoEngine:
    """A compiled MjModel of the URDF and the qpos address of every coordinate."""

    model: object  # mujoco.MjModel
    data: object  # mujoco.MjData
    qpos_index: tuple[int, ...]  # q_k sits at qpos[qpos_index[k - 1]]
    bodies: dict[str, int]  # link name -> body id
    name: str = NAME

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.bodies)

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every body at coordinates q (N, 18)."""
        mujoco = _mujoco()
        q = as_q(q)
        out = {link: np.tile(np.eye(4), (q.shape[0], 1, 1)) for link in self.bodies}
        index = list(self.qpos_index)
        for k, row in enumerate(q):
            self.data.qpos[index] = row
            mujoco.mj_kinematics(self.model, self.data)
            for link, body in self.bodies.items():
                out[link][k, :3, :3] = self.data.xmat[body].reshape(3, 3)
                out[link][k, :3, 3] = self.data.xpos[body]
        return out


def prepare(tree: etree._ElementTree, base_dir: Path, meshes: bool) -> bytes:
    """The URDF text MuJoCo compiles: meshes made absolute, or dropped when absent."""
    root = tree.getroot()
    extension = root.find("mujoco")
    if extension is None:
        extension = etree.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = etree.SubElement(extension, "compiler")
    if meshes:
        compiler.set("strippath", "false")
        compiler.attrib.pop("meshdir", None)
        for mesh in root.iter("mesh"):
            mesh.set("filename", str(resolve_mesh(mesh.get("filename"), base_dir).resolve()))
    else:
        for geometry in root.xpath("link/visual | link/collision"):
            geometry.getparent().remove(geometry)
    return etree.tostring(tree, encoding="UTF-8")


def _bodies(model, mujoco) -> dict[str, int]:
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(model.nbody)}


def _qpos_index(model, mujoco, path: Path) -> tuple[int, ...]:
    index = []
    for name in COORDINATE_NAMES:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise InputError(f"URDF {path}: MuJoCo finds no joint named {name!r}")
        index.append(int(model.jnt_qposadr[joint]))
    return tuple(index)


def load(path: Path, meshes: bool | None = None) -> MujocoEngine:
    """Compile a URDF file with MuJoCo.

    ``meshes``: None uses them when they all exist, True requires them, False drops them.
    """
    mujoco = _mujoco()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"URDF {path}: no such file")
    tree = etree.parse(str(path))
    if meshes is None:
        meshes = meshes_present(tree.getroot(), path.parent)
    elif meshes:
        check_meshes(tree.getroot(), path.parent, f"URDF {path}")
    model = mujoco.MjModel.from_xml_string(prepare(tree, path.parent, meshes).decode("utf-8"))
    if model.nq != len(COORDINATE_NAMES):
        raise InputError(f"URDF {path}: MuJoCo finds nq = {model.nq}; expected 18")
    return MujocoEngine(
        model, mujoco.MjData(model), _qpos_index(model, mujoco, path), _bodies(model, mujoco)
    )
