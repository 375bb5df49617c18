"""OpenSim 4.6 and its Moco as judges of a Moco-ready model (``meii_exo_moco.osim``).

A Moco-ready model has fewer coordinates than the ``.osim`` (its passive joints are welded),
so it is read by name, not as q1..q18: :func:`load` gives a :class:`MocoModelEngine` that

- poses the model at full configurations q (N, 18), setting only the coordinates it has
  (:meth:`~MocoModelEngine.link_poses`, :meth:`~MocoModelEngine.constraint_errors`);
- gives M and g of the open tree in the order of :attr:`~MocoModelEngine.names`
  (:meth:`~MocoModelEngine.dynamics`, as ``opensim_engine.OpenSimEngine.dynamics``: the
  auxiliary wrist body, if the model has one, set to the RPS variables of each
  configuration and following its weld);
- reads every body's mass properties and every force's and constraint's kind;
- asks Moco itself (:func:`moco_refusal`): a plain ``opensim.MocoStudy`` with the file's
  model, its problem's representation created (where Moco checks the model, locked
  coordinates first) and a CasADi solver set up, with no code of this project between.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from meii_model.engines.opensim_engine import (
    captured_log,
    exception_reason,
    ground_pose,
    load_model,
    opensim_module,
    speed_slot,
    tree_dynamics,
)
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_INDEX, as_q
from meii_model.robot import physics


@dataclass(frozen=True)
class MassProperties:
    """One body's mass (kg), centre of mass (3,) and inertia (3, 3) about it, as OpenSim
    holds them."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(eq=False)
class MocoModelEngine:
    """A loaded Moco-ready model: coordinates by name, q1..q18 indices for the ones it has."""

    path: Path
    model: Any  # opensim.Model
    state: Any
    names: tuple[str, ...]  # the model's coordinates, in its coordinate set's order
    coordinates: tuple[Any, ...]
    locked: tuple[str, ...]  # coordinates locked in the file (a Moco-ready model has none)
    bodies: dict[str, Any]
    log: str
    #: The auxiliary wrist coordinates (``physics.WRIST_COORDINATES`` order), or none; not
    #: in :attr:`names`.
    auxiliary: tuple[Any, ...] = ()

    @property
    def index(self) -> list[int]:
        """q_k - 1 of every coordinate in :attr:`names` (KeyError for a foreign name)."""
        return [COORDINATE_INDEX[name] for name in self.names]

    def _set(self, row: np.ndarray) -> None:
        for coordinate, k in zip(self.coordinates, self.index, strict=True):
            coordinate.setValue(self.state, float(row[k]), False)
        if self.auxiliary:
            for coordinate, value in zip(self.auxiliary, physics.wrist_values(row)[0],
                                         strict=True):  # fmt: skip
                coordinate.setValue(self.state, float(value), False)
        self.model.realizePosition(self.state)

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """Ground pose (N, 4, 4) of every body at the full configurations ``q`` (N, 18):
        the coordinates the model lacks are ignored (they are welded at its settings)."""
        q = as_q(q)
        poses = {name: np.zeros((q.shape[0], 4, 4)) for name in self.bodies}
        for i, row in enumerate(q):
            self._set(row)
            for name, body in self.bodies.items():
                poses[name][i] = ground_pose(body, self.state)
        return poses

    def constraint_errors(self, q) -> np.ndarray:
        """``State.getQErr()`` (N, k) at the full configurations ``q`` (N, 18)."""
        q = as_q(q)
        rows = []
        for row in q:
            self._set(row)
            rows.append(self.state.getQErr().to_numpy().copy())
        return np.array(rows).reshape(q.shape[0], -1)

    def speed_order(self) -> tuple[int, ...]:
        """The u slot of each coordinate of :attr:`names` (probed with unit speeds, as
        ``OpenSimEngine.speed_index``)."""
        osim = opensim_module()
        state = osim.State(self.state)
        out = []
        for name, coordinate in zip(self.names, self.coordinates, strict=True):
            state.updU().setToZero()
            coordinate.setSpeedValue(state, 1.0)
            self.model.realizeVelocity(state)
            u = state.getU().to_numpy()
            slots = np.flatnonzero(u)
            if len(slots) != 1 or u[slots[0]] != 1.0:
                raise ValueError(f"coordinate {name}: its speed is not one u slot")
            out.append(int(slots[0]))
        return tuple(out)

    def dynamics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """M (N, n, n) and g (N, n) of the open tree (constraints ignored, speeds zero) at
        the full configurations ``q`` (N, 18), rows and columns in :attr:`names` order, with
        the file's gravity (g: the residual of the gravity body forces)."""
        osim = opensim_module()
        aux = [speed_slot(osim.State(self.state), c) for c in self.auxiliary]
        return tree_dynamics(self.model, self.state, self._set, as_q(q), self.speed_order(),
                             aux)  # fmt: skip

    def mass_properties(self) -> dict[str, MassProperties]:
        """Body name -> its mass properties as OpenSim holds them."""
        out = {}
        for name, body in self.bodies.items():
            inertia = body.getInertia()
            moments, products = inertia.getMoments(), inertia.getProducts()
            i = np.diag([moments.get(k) for k in range(3)])
            i[0, 1] = i[1, 0] = products.get(0)
            i[0, 2] = i[2, 0] = products.get(1)
            i[1, 2] = i[2, 1] = products.get(2)
            com = np.array([body.getMassCenter().get(k) for k in range(3)])
            out[name] = MassProperties(float(body.getMass()), com, i)
        return out

    def components(self, kind: str) -> dict[str, str]:
        """Name -> concrete class of every force (``kind`` "force") or constraint
        ("constraint") of the model."""
        items = self.model.getForceSet() if kind == "force" else self.model.getConstraintSet()
        return {items.get(i).getName(): items.get(i).getConcreteClassName()
                for i in range(items.getSize())}  # fmt: skip

    def actuator_bounds(self) -> dict[str, tuple[str, float, float]]:
        """CoordinateActuator name -> (its coordinate, min, max force): the control bounds
        times ``optimal_force``."""
        osim = opensim_module()
        forces = self.model.getForceSet()
        out = {}
        for i in range(forces.getSize()):
            actuator = osim.CoordinateActuator.safeDownCast(forces.get(i))
            if actuator is None:
                continue
            f = actuator.getOptimalForce()
            out[actuator.getName()] = (actuator.getCoordinate().getName(),
                                       actuator.getMinControl() * f, actuator.getMaxControl() * f)
        return out


def load(path) -> MocoModelEngine:
    """Load a Moco-ready model with OpenSim and initialise it (``initSystem``)."""
    model, state, log = load_model(path)
    path = Path(path)
    coordinate_set = model.getCoordinateSet()
    every = tuple(coordinate_set.get(i) for i in range(coordinate_set.getSize()))
    locked = tuple(c.getName() for c in every if c.getLocked(state))
    coordinates = tuple(c for c in every if c.getName() not in physics.WRIST_COORDINATES)
    auxiliary = tuple(coordinate_set.get(name) for name in physics.WRIST_COORDINATES
                      if coordinate_set.contains(name))  # fmt: skip
    names = tuple(c.getName() for c in coordinates)
    body_set = model.getBodySet()
    bodies = {body_set.get(i).getName(): body_set.get(i) for i in range(body_set.getSize())}
    return MocoModelEngine(path, model, state, names, coordinates, locked, bodies, log,
                           auxiliary)


def joint_transforms(path) -> dict[str, np.ndarray]:
    """Joint name -> the pose (4, 4) of its child frame in its parent frame, measured by
    OpenSim in the default pose of the model at ``path`` (``initSystem``'s assembly): the
    transform :func:`meii_model.writers.moco.weld_locked_joints` welds a joint at, for any
    joint type and any coordinate function."""
    osim = opensim_module()
    with captured_log():
        try:
            model = osim.Model(str(path))
            state = model.initSystem()
        except RuntimeError as exc:
            raise InputError(f"{path}: OpenSim cannot load it: {exception_reason(exc)}") from None
    joints = model.getJointSet()
    out = {}
    for i in range(joints.getSize()):
        joint = joints.get(i)
        parent = ground_pose(joint.getParentFrame(), state)
        child = ground_pose(joint.getChildFrame(), state)
        out[joint.getName()] = np.linalg.solve(parent, child)
    return out


def moco_reason(exc: Exception) -> str:
    """The message of a Moco exception: after the ``std::exception in '...':`` prefix of
    its first line when it has one (the lines after it say where it was thrown), else
    OpenSim's informative line."""
    first = next((line.strip() for line in str(exc).splitlines() if line.strip()), "")
    head, sep, rest = first.partition("': ")
    if first.startswith("std::exception in") and sep and rest.strip():
        return rest.strip()
    return exception_reason(exc)


def moco_refusal(path) -> str | None:
    """None when OpenSim's own ``MocoStudy`` takes the file as written (its model set from
    the file, the problem's representation created, a CasADi solver initialised); otherwise
    Moco's reason."""
    osim = opensim_module()
    osim.Logger.setLevelString("error")  # Moco warns of massless bodies: not a refusal
    try:
        study = osim.MocoStudy()
        problem = study.updProblem()
        problem.setModel(osim.Model(str(path)))
        problem.setTimeBounds(0.0, 1.0)
        problem.createRep()
        study.initCasADiSolver()
    except RuntimeError as exc:
        return moco_reason(exc)
    finally:
        osim.Logger.setLevelString("warn")
    return None


__all__ = ["MassProperties", "MocoModelEngine", "joint_transforms", "load", "moco_reason",
           "moco_refusal"]  # fmt: skip
