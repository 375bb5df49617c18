"""MuJoCo reading the MJCF (``meii_exo.xml``): poses, equality residuals, M and g, a drop.

``load`` compiles the file as written (meshes through its ``meshdir``; without them, when
``meshes`` is False, the mesh assets and geoms are dropped first). ``link_poses`` gives every
body and every site (the closure points ``rail<i>_tip``, ``wrist_ring_b<i>``, named as the
URDF's closure links) at coordinates q; ``equality_residuals`` the violation of every
equality constraint (the closures' distance, the locks' joint offset) after ``mj_forward``;
``dynamics`` M(q) and g(q) with the file's own gravity; ``drop`` the passive drop from the
``neutral`` keyframe (actuators off) with the file's solver options.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines._common import (
    check_size,
    dynamics_per_configuration,
    parse_file,
)
from meii_model.engines.mujoco_engine import full_mass, joint_addresses
from meii_model.errors import InputError, require
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q

NAME = "mujoco"


def _mujoco():
    return require("mujoco", "engines")


@dataclass(frozen=True)
class Drop:
    """A passive drop: times (T,), q1..q18 (T, 18) and the worst closure gap (T,) (m)."""

    time: np.ndarray
    q: np.ndarray
    gap: np.ndarray
    wall: float  # s of wall time for the simulation
    warnings: int  # MuJoCo's warning counters, summed


@dataclass(frozen=True, eq=False)
class MjcfEngine:
    """A compiled MjModel of the MJCF and the qpos and dof address of every coordinate."""

    model: object
    data: object
    qpos_index: tuple[int, ...]
    dof_index: tuple[int, ...]
    bodies: dict[str, int]
    sites: dict[str, int]
    name: str = NAME

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.bodies) + tuple(self.sites)

    def _set(self, row) -> None:
        self.data.qpos[list(self.qpos_index)] = row

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every body and site at coordinates q (N, 18)."""
        mujoco = _mujoco()
        q = as_q(q)
        out = {name: np.tile(np.eye(4), (q.shape[0], 1, 1)) for name in self.link_names}
        for k, row in enumerate(q):
            self._set(row)
            mujoco.mj_kinematics(self.model, self.data)
            for name, body in self.bodies.items():
                out[name][k, :3, :3] = self.data.xmat[body].reshape(3, 3)
                out[name][k, :3, 3] = self.data.xpos[body]
            for name, site in self.sites.items():
                out[name][k, :3, :3] = self.data.site_xmat[site].reshape(3, 3)
                out[name][k, :3, 3] = self.data.site_xpos[site]
        return out

    def equality_residuals(self, q=None) -> dict[str, np.ndarray]:
        """Equality name -> (N,) violation (m for a connect, rad or m for a joint lock) at
        coordinates q (N, 18), or at the ``neutral`` keyframe when q is None."""
        mujoco = _mujoco()
        model, data = self.model, self.data
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, i)
                 for i in range(model.neq)]  # fmt: skip
        rows = [None] if q is None else list(as_q(q))
        out = {name: np.empty(len(rows)) for name in names}
        for k, row in enumerate(rows):
            if row is None:
                mujoco.mj_resetDataKeyframe(model, data, 0)
            else:
                self._set(row)
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            eq = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
            ids, pos = data.efc_id[eq], data.efc_pos[eq]
            for i, name in enumerate(names):
                out[name][k] = float(np.linalg.norm(pos[ids == i]))
        return out

    def dynamics(self, q, gravity=None) -> tuple[np.ndarray, np.ndarray]:
        """M (N, 18, 18) and g (N, 18), rows and columns q1..q18, with the file's gravity
        (or ``gravity`` in the world frame). Constraints are ignored (the open tree)."""
        mujoco = _mujoco()
        model, data = self.model, self.data
        saved = model.opt.gravity.copy()
        if gravity is not None:
            model.opt.gravity[:] = np.asarray(gravity, dtype=float)
        full = np.zeros((model.nv, model.nv))

        def compute(row):
            self._set(row)
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            full_mass(mujoco, model, data, full)
            return full, data.qfrc_bias

        try:
            return dynamics_per_configuration(q, compute, self.dof_index)
        finally:
            model.opt.gravity[:] = saved

    def drop(self, duration: float = 1.0, every: int = 1, friction: bool = True) -> Drop:
        """The passive drop: from the ``neutral`` keyframe, actuators off, ``duration`` s of
        ``mj_step`` with the file's options; every ``every``-th step recorded. ``friction``
        False: without the file's damping and frictionloss (joints and tendons)."""
        model = self.model
        if friction:
            return self._drop(duration, every)
        fields = ("dof_damping", "dof_frictionloss", "tendon_damping", "tendon_frictionloss")
        saved = {name: getattr(model, name).copy() for name in fields}
        try:
            for name in fields:
                getattr(model, name)[:] = 0.0
            return self._drop(duration, every)
        finally:
            for name, values in saved.items():
                getattr(model, name)[:] = values

    def _drop(self, duration: float, every: int) -> Drop:
        mujoco = _mujoco()
        model, data = self.model, self.data
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.ctrl[:] = 0.0
        mujoco.mj_forward(model, data)
        steps = int(round(duration / model.opt.timestep))
        pairs = self._closure_sites()
        index = list(self.qpos_index)
        times, qs, gaps = [0.0], [data.qpos[index].copy()], [self._gap(pairs)]
        start = time.perf_counter()
        for step in range(1, steps + 1):
            mujoco.mj_step(model, data)
            if step % every == 0 or step == steps:
                times.append(float(data.time))
                qs.append(data.qpos[index].copy())
                gaps.append(self._gap(pairs))
        wall = time.perf_counter() - start
        warnings = int(sum(w.number for w in data.warning))
        return Drop(np.array(times), np.array(qs), np.array(gaps), wall, warnings)

    def _closure_sites(self) -> list[tuple[int, int]]:
        mujoco = _mujoco()
        model = self.model
        pairs = []
        for i in range(model.neq):
            if model.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT and model.eq_objtype[i] == \
                    mujoco.mjtObj.mjOBJ_SITE:  # fmt: skip
                pairs.append((int(model.eq_obj1id[i]), int(model.eq_obj2id[i])))
        return pairs

    def _gap(self, pairs) -> float:
        xpos = self.data.site_xpos
        return max((float(np.linalg.norm(xpos[a] - xpos[b])) for a, b in pairs), default=0.0)


def _names(model, mujoco, kind, count) -> dict[str, int]:
    return {mujoco.mj_id2name(model, kind, i): i for i in range(count)}


def without_meshes(tree: etree._ElementTree) -> bytes:
    """The MJCF without its mesh assets and mesh geoms (kinematics and dynamics need none:
    the inertials are explicit)."""
    root = tree.getroot()
    for el in root.xpath("asset/mesh | //geom[@mesh]"):
        el.getparent().remove(el)
    return etree.tostring(tree, encoding="UTF-8")


def load(path: Path, meshes: bool | None = None) -> MjcfEngine:
    """Compile an MJCF file. ``meshes``: None or True loads the file as written (its meshes
    through ``meshdir``), False drops the meshes first."""
    mujoco = _mujoco()
    path = Path(path)
    source = f"MJCF {path}"
    if not path.is_file():
        raise InputError(f"{source}: no such file")
    tree = parse_file(path, source)
    if meshes is False:
        spec_text = without_meshes(tree).decode("utf-8")
        model = mujoco.MjModel.from_xml_string(spec_text)
    else:
        model = mujoco.MjModel.from_xml_path(str(path))
    check_size(source, "MuJoCo", model.nq)

    qpos, dof = joint_addresses(mujoco, model, source)
    bodies = _names(model, mujoco, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    sites = _names(model, mujoco, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
    return MjcfEngine(model, mujoco.MjData(model), qpos, dof, bodies, sites)


__all__ = ["COORDINATE_NAMES", "Drop", "MjcfEngine", "load", "without_meshes"]
