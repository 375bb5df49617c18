"""MuJoCo reading the MJCF (``meii_exo.xml``): poses, equality residuals, M and g, a drop.

``load`` compiles the file as written (meshes through its ``meshdir``; without them, when
``meshes`` is False, the mesh assets and geoms are dropped first). ``link_poses`` gives every
body and every site (the closure points ``rail<i>_tip``, ``wrist_ring_b<i>``, named as the
URDF's closure links) at coordinates q; ``equality_residuals`` the violation of every
equality constraint (the closures' distance, the locks' joint offset, the wrist body's weld)
after ``mj_forward``; ``dynamics`` M(q) and g(q) with the file's own gravity; ``drop`` the
passive drop from the ``neutral`` keyframe (actuators off) with the file's solver options.

A file with the auxiliary wrist body (``physics.wrist_body``) has six more joints
(``wrist_xc`` ... ``wrist_gamma``); wherever q1..q18 are set, they are set to the RPS variables
of that configuration (``physics.wrist_values``), which puts the body where its weld holds
it, and ``dynamics`` gives the dynamics of q1..q18 with the body following its weld
(``_common.welded_dynamics``, the weld's Jacobian from ``mj_jacSite``).
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines._common import (
    check_size,
    dynamics_per_configuration,
    parse_file,
    welded_dynamics,
)
from meii_model.engines.mujoco_engine import full_mass, joint_addresses
from meii_model.errors import InputError, require
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q
from meii_model.robot import physics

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
    #: The auxiliary wrist coordinates' qpos and dof addresses (``physics.WRIST_COORDINATES``
    #: order), empty for a file without the wrist body.
    aux_qpos: tuple[int, ...] = ()
    aux_dof: tuple[int, ...] = ()

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.bodies) + tuple(self.sites)

    def _set(self, row) -> None:
        self.data.qpos[list(self.qpos_index)] = row
        if self.aux_qpos:
            self.data.qpos[list(self.aux_qpos)] = physics.wrist_values(row)[0]

    def soft_law(self, joint: str) -> dict[str, float]:
        """What MuJoCo's soft constraints on ``joint`` amount to, from the compiled model:
        the limit's stiffness and damping (``KBIP`` and ``R = (1 - d) / d dof_invweight0``:
        ``k_eff = K d / R``, ``b_eff = B / R``), the frictionloss's ramp (``B / R``) and
        bound, and the inertia each adds (``1 / R``), per unit (N m/rad, N m s/rad, N/m, ...).
        A row with an impedance that varies (``solimp[0] != solimp[1]``) gets NaN."""
        mujoco = _mujoco()
        model = self.model
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        dof = int(model.jnt_dofadr[j])
        weight = float(model.dof_invweight0[dof])

        def law(solref, solimp):
            d0, dmax = float(solimp[0]), float(solimp[1])
            if d0 != dmax:
                return np.nan, np.nan, np.nan
            r = (1.0 - dmax) * weight / dmax
            if solref[0] > 0:  # standard form: time constant and damping ratio
                k = 1.0 / (dmax * dmax * solref[0] ** 2 * solref[1] ** 2)
                b = 2.0 / (dmax * solref[0])
            else:
                k, b = -solref[0] / (dmax * dmax), -solref[1] / dmax
            return float(k * dmax / r), float(b / r), float(1.0 / r)

        stiffness, damping, limit_inertia = law(model.jnt_solref[j], model.jnt_solimp[j])
        _, ramp, friction_inertia = law(model.dof_solref[dof], model.dof_solimp[dof])
        return {"limited": bool(model.jnt_limited[j]), "weight": weight, "stiffness": stiffness,
                "damping": damping, "limit_inertia": limit_inertia,
                "frictionloss": float(model.dof_frictionloss[dof]), "friction_ramp": ramp,
                "friction_inertia": friction_inertia, "viscous": float(model.dof_damping[dof])}

    def _weld_jacobian(self) -> np.ndarray:
        """The wrist weld's velocity Jacobian (6, nv) at the current state: the difference of
        its two sites' translational and rotational Jacobians (``mj_jacSite``)."""
        mujoco = _mujoco()
        model, data = self.model, self.data
        weld = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, physics.WRIST_WELD)
        rows = []
        for site in (model.eq_obj1id[weld], model.eq_obj2id[weld]):
            jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
            mujoco.mj_jacSite(model, data, jacp, jacr, int(site))
            rows.append(np.vstack([jacp, jacr]))
        return rows[1] - rows[0]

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
        (or ``gravity`` in the world frame). The loops are ignored (the open tree); the
        wrist body, if any, follows its weld (``_common.welded_dynamics``)."""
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
            if not self.aux_dof:
                return full[np.ix_(self.dof_index, self.dof_index)], \
                    data.qfrc_bias[list(self.dof_index)]  # fmt: skip
            return welded_dynamics(full, data.qfrc_bias, self._weld_jacobian(),
                                   self.dof_index, self.aux_dof)  # fmt: skip

        try:
            return dynamics_per_configuration(q, compute, range(18))
        finally:
            model.opt.gravity[:] = saved

    def digest(self) -> str:
        """SHA-256 of the compiled model (its MJB bytes: the file, its meshes and every
        option as MuJoCo holds them): equal digests simulate alike."""
        mujoco = _mujoco()
        buffer = np.zeros(mujoco.mj_sizeModel(self.model), dtype=np.uint8)
        mujoco.mj_saveModel(self.model, None, buffer)
        return hashlib.sha256(buffer.tobytes()).hexdigest()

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
        """The site pairs every connect (the loops) and weld (the wrist body) holds together."""
        mujoco = _mujoco()
        model = self.model
        pairs = []
        kinds = (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD))
        site = int(mujoco.mjtObj.mjOBJ_SITE)
        for i in range(model.neq):
            if int(model.eq_type[i]) in kinds and int(model.eq_objtype[i]) == site:
                pairs.append((int(model.eq_obj1id[i]), int(model.eq_obj2id[i])))
        return pairs

    def _gap(self, pairs) -> float:
        xpos = self.data.site_xpos
        return max((float(np.linalg.norm(xpos[a] - xpos[b])) for a, b in pairs), default=0.0)


def set_passive(model, data, settings: dict[str, float]) -> None:
    """Change passive settings of a running MJCF simulation (docs/mujoco.md, "Changing a
    setting at run time"): for each coordinate of ``settings`` (a passive one: q1-q5, q7,
    q18; SI units), its lock's target (``eq_data[lock][0]``, the ``polycoef`` constant) and
    its joint's ``qpos`` together, its ``qvel`` to 0, then ``mj_forward``. Setting the lock
    alone would leave the joint where it was, and the lock would then slam it to the new
    value within its time constant (measured: 30 deg in 50 ms, the loops open 5.6 mm); with
    both set, the state is a rebuilt model's (``meii-model build`` with the new settings)
    at its keyframe, bit for bit. The joint's value in every keyframe is set too, so that a
    later ``mj_resetDataKeyframe`` starts where the locks hold (the rebuilt model's
    keyframe). The passive joints lie above frame 5 or on the ring, so the wrist's loops and
    the wrist body stay closed.

    Every setting is checked before any is applied (InputError, nothing changed): a name
    that is not a locked joint of the file, a value that is not a finite number or lies
    outside the joint's range in the file."""
    mujoco = _mujoco()
    from meii_model.writers.mjcf import lock_name

    targets = []
    for name, value in settings.items():
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        lock = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, lock_name(name))
        if joint < 0 or lock < 0:
            raise InputError(f"{name}: not a locked (passive) joint of this MJCF")
        low, high = (float(v) for v in model.jnt_range[joint])
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number) or not low <= number <= high:
            raise InputError(f"{name} = {value!r}: a finite value within its range "
                             f"{low!r} .. {high!r} is allowed (SI units)")  # fmt: skip
        targets.append((joint, lock, number))
    for joint, lock, number in targets:
        address = model.jnt_qposadr[joint]
        model.eq_data[lock][0] = number
        model.key_qpos[:, address] = number
        data.qpos[address] = number
        data.qvel[model.jnt_dofadr[joint]] = 0.0
    mujoco.mj_forward(model, data)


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
    aux_qpos, aux_dof = auxiliary_addresses(mujoco, model, source)
    check_size(source, "MuJoCo", model.nq, len(aux_qpos))
    qpos, dof = joint_addresses(mujoco, model, source)
    bodies = _names(model, mujoco, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    sites = _names(model, mujoco, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
    return MjcfEngine(model, mujoco.MjData(model), qpos, dof, bodies, sites, NAME, aux_qpos,
                      aux_dof)  # fmt: skip


def auxiliary_addresses(mujoco, model, source: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(qpos, dof) addresses of the auxiliary wrist joints, in ``physics.WRIST_COORDINATES``
    order: all six, or none (an InputError naming ``source`` for some but not all)."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
           for n in physics.WRIST_COORDINATES]  # fmt: skip
    if all(i < 0 for i in ids):
        return (), ()
    missing = [n for n, i in zip(physics.WRIST_COORDINATES, ids, strict=True) if i < 0]
    if missing:
        raise InputError(f"{source}: MuJoCo finds the wrist body's joints but not "
                         f"{', '.join(missing)}")  # fmt: skip
    return (tuple(int(model.jnt_qposadr[i]) for i in ids),
            tuple(int(model.jnt_dofadr[i]) for i in ids))  # fmt: skip


__all__ = [
    "COORDINATE_NAMES", "Drop", "MjcfEngine", "auxiliary_addresses", "load", "set_passive",
    "without_meshes",
]
