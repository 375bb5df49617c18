"""MuJoCo: forward kinematics of a URDF file through MuJoCo's own URDF import.

The written URDF carries ``<mujoco><compiler fusestatic="false" inertiafromgeom="false"/>``
so every link stays a MuJoCo body (the ring and the closure frames hang on fixed joints) and
no link takes a mass from its meshes. MuJoCo refuses massless *moving* links ("mass and
inertia of moving bodies must be larger than mjMINVAL"): the URDF gives each massless link
the stand-in inertial (``model.Inertial.stand_in``, docs/urdf.md), and the same element's
``boundmass``/``boundinertia`` (:data:`MASS_BOUNDS`, MuJoCo's documented remedy for URDF
dummy links, equal to the stand-in) keep a hand-edited URDF loadable too.

Meshes are used when every referenced file exists, with absolute paths (MuJoCo's URDF import
would otherwise keep only each file's name); otherwise visual and collision elements are
dropped before compiling. ``link_poses`` writes qpos through ``jnt_qposadr`` by joint name,
runs ``mj_kinematics`` and reads ``xpos``/``xmat`` of every body. ``dynamics`` runs
``mj_forward`` with qvel = 0 and reads the mass matrix (``mj_fullM``) and the bias force
``qfrc_bias`` (gravity and Coriolis, on the left side of M qacc + qfrc_bias = forces: at
qvel = 0 it is the gravity generalized force g(q), with the same sign as Pinocchio's).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines._common import (
    check_size,
    coordinate_addresses,
    dynamics_per_configuration,
    parse_file,
)
from meii_model.engines.yourdfpy_engine import check_meshes, resolve_mesh
from meii_model.errors import InputError, require
from meii_model.kinematics.serial import as_q
from meii_model.writers.urdf import MUJOCO_COMPILER

NAME = "mujoco"

#: Lower bounds MuJoCo puts on every body's mass (kg) and principal inertia (kg m^2): the
#: stand-in's values, so they bind nothing in a written URDF (the smallest Section 4 values
#: are 0.0599 kg and ~9e-6 kg m^2).
MASS_BOUNDS = {key: MUJOCO_COMPILER[key] for key in ("boundmass", "boundinertia")}


def _mujoco():
    return require("mujoco", "engines")


@dataclass(frozen=True, eq=False)
class MujocoEngine:
    """A compiled MjModel of the URDF and the qpos and dof address of every coordinate."""

    model: object  # mujoco.MjModel
    data: object  # mujoco.MjData
    qpos_index: tuple[int, ...]  # q_k sits at qpos[qpos_index[k - 1]]
    dof_index: tuple[int, ...]  # and its rate at qvel[dof_index[k - 1]]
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

    def dynamics(self, q, gravity) -> tuple[np.ndarray, np.ndarray]:
        """M (N, 18, 18) and g (N, 18) of the tree at coordinates q (N, 18), rows and columns
        q1..q18; ``gravity`` (3,) m/s^2 in the world frame (set in ``opt.gravity``: a URDF
        carries none and MuJoCo's default is (0, 0, -9.81)). The massless links carry the
        URDF's stand-in inertials."""
        mujoco = _mujoco()
        model, data = self.model, self.data
        model.opt.gravity[:] = np.asarray(gravity, dtype=float)
        full = np.zeros((model.nv, model.nv))
        index = list(self.qpos_index)

        def compute(row):
            data.qpos[index] = row
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            full_mass(mujoco, model, data, full)
            return full, data.qfrc_bias

        return dynamics_per_configuration(q, compute, self.dof_index)


def full_mass(mujoco, model, data, out: np.ndarray) -> None:
    """The dense mass matrix into ``out``: ``mj_fullM(m, d, dst)`` (MuJoCo 4); MuJoCo 3
    took the sparse matrix instead, ``mj_fullM(m, dst, d.qM)``."""
    try:
        mujoco.mj_fullM(model, data, out)
    except TypeError:  # pragma: no cover - MuJoCo 3
        mujoco.mj_fullM(model, out, data.qM)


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


def joint_addresses(mujoco, model, source: str):
    """(qpos, dof): the address of every coordinate's joint in a compiled MjModel, in q order
    (``coordinate_addresses``: a missing joint is an error naming ``source``)."""

    def address(table):
        def of(name: str):
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            return None if joint < 0 else table[joint]

        return coordinate_addresses(source, "MuJoCo", of)

    return address(model.jnt_qposadr), address(model.jnt_dofadr)


def _bodies(model, mujoco) -> dict[str, int]:
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(model.nbody)}


def load(path: Path, meshes: bool = False) -> MujocoEngine:
    """Compile a URDF file with MuJoCo.

    ``meshes``: True requires them (an InputError names the first missing one), False drops
    them.
    """
    mujoco = _mujoco()
    path = Path(path)
    source = f"URDF {path}"
    if not path.is_file():
        raise InputError(f"{source}: no such file")
    tree = parse_file(path, source)
    if meshes:
        check_meshes(tree.getroot(), path.parent, source)
    model = mujoco.MjModel.from_xml_string(prepare(tree, path.parent, meshes).decode("utf-8"))
    check_size(source, "MuJoCo", model.nq)

    qpos, dof = joint_addresses(mujoco, model, source)
    return MujocoEngine(model, mujoco.MjData(model), qpos, dof, _bodies(model, mujoco))
