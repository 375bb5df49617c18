"""OpenSim 4.6 as a judge of the ``.osim`` file: load it, pose it, assemble it.

``load(path)`` reads the model with OpenSim's own parser and ``initSystem`` (which assembles
the default pose), capturing every warning and error OpenSim logs meanwhile in
``Engine.log``; OpenSim looks for the file's meshes itself (a missing one is a warning in
that log), so ``load``'s ``meshes`` argument is accepted and ignored. The engine then
answers:

- :meth:`OpenSimEngine.link_poses`: the pose in ground of every body for coordinates ``q``
  (N, 18), set with ``Coordinate.setValue(state, v, False)`` (no assembly) and read with
  ``Frame.getTransformInGround``; ground is reported as ``"world"``.
- :meth:`OpenSimEngine.constraint_errors`: ``State.getQErr()`` at ``q``: the loop-closure
  errors, 3 per PointConstraint (m).
- :meth:`OpenSimEngine.assemble_with_rails_locked`: OpenSim's own assembler with the rails
  locked at given lengths: OpenSim's forward kinematics of the wrist.
- :meth:`OpenSimEngine.dynamics`: the mass matrix (``calcM``) and the gravity generalized
  force (the residual of the gravity body forces, ``calcResidualForceIgnoringConstraints``)
  of the open tree, constraints ignored, with the file's gravity, rows and columns in the
  order q1..q18 (:attr:`OpenSimEngine.speed_index` maps OpenSim's u order to them).

:func:`reprint_differences` prints a loaded model (or a file it loads) back with
``printToXML`` and lists every value of the file that did not survive: OpenSim drops
unknown or misspelled elements silently, even at debug level, so this is the only way to
see them. It then loads the reprint again (:func:`reload_differences`): no new warning, the
loops closed at its default pose, every body where the original's default pose puts it.

The engine's working state has every coordinate unlocked (OpenSim refuses ``setValue`` on a
locked coordinate, and a pose for validation may move the passive ones); the file's locks
apply in :meth:`assemble_with_rails_locked` and in ``default_constraint_errors``.

A file with the auxiliary wrist body (``physics.wrist_body``: coordinates ``wrist_xc`` ...
``wrist_gamma``, a WeldConstraint to the ring) is posed the same way: wherever q1..q18 are
set, the auxiliary coordinates are set to the RPS variables of that configuration
(``physics.wrist_values``), which closes the weld; :meth:`OpenSimEngine.dynamics` gives the
dynamics of q1..q18 with the body following the weld (``_common.welded_dynamics``, the weld's
Jacobian probed from the velocity errors ``getUErr``).

OpenSim is imported lazily. Importing it through this module removes OpenSim's file sink
(no ``opensim.log`` in the working directory) and sets its log level to "warn" (a quiet
console).
"""

from __future__ import annotations

import contextlib
import functools
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from meii_model.engines._common import SAFE_PARSER, welded_dynamics
from meii_model.errors import InputError, SolverError, ValidationFailed, require
from meii_model.kinematics.rps import TRAVEL_TOLERANCE
from meii_model.kinematics.serial import (
    COORDINATE_INDEX,
    COORDINATE_NAMES,
    COORDINATES,
    DEPENDENT,
    as_q,
)
from meii_model.robot import physics

#: The coordinates the rails set (q12-q14, l1-l3).
RAIL_COORDINATES = ("rail1_translation", "rail2_translation", "rail3_translation")
RAIL_INDEX = [COORDINATE_INDEX[name] for name in RAIL_COORDINATES]
#: Accuracy asked of OpenSim's AssemblySolver (its default is 1e-9).
ASSEMBLY_ACCURACY = 1e-10
#: Indices (q_k - 1) of the coordinates the RPS loop sets: what the assembler may move.
DEPENDENT_INDEX = frozenset(c.q - 1 for c in COORDINATES if c.role == DEPENDENT)
GROUND_NAME = "world"  # the model's name for frame 0, OpenSim's Ground

_OPENSIM: Any = None


def opensim_module():
    """``opensim``, imported once, with its file sink removed and its console quiet."""
    global _OPENSIM
    if _OPENSIM is None:
        osim = require("opensim", "opensim")
        osim.Logger.removeFileSink()  # before anything is logged: no opensim.log in cwd
        osim.Logger.setLevelString("warn")
        _OPENSIM = osim
    return _OPENSIM


@contextlib.contextmanager
def captured_log() -> Iterator[Any]:
    """Collect what OpenSim logs (at "warn" level: warnings and errors only) in a
    ``StringLogSink``; read it with ``sink.getString()``."""
    osim = opensim_module()
    sink = osim.StringLogSink()
    osim.Logger.addSink(sink)
    try:
        yield sink
    finally:
        osim.Logger.removeSink(sink)


def speed_slot(state, coordinate) -> int:
    """The u slot of ``coordinate`` in ``state`` (probed with a unit speed; ``state``'s
    speeds are left at zero but that one)."""
    state.updU().setToZero()
    coordinate.setSpeedValue(state, 1.0)
    return int(np.flatnonzero(state.getU().to_numpy())[0])


def tree_dynamics(model, state, set_row, q, slots, auxiliary=()) -> tuple[np.ndarray, np.ndarray]:
    """M (N, n, n) and g (N, n) of the open tree (constraints ignored, speeds zero) at each
    row of ``q``, which ``set_row(row)`` poses in ``state``, in the u ``slots`` (n of them),
    with the file's gravity. g is the residual ``calcResidualForceIgnoringConstraints`` of
    the gravity body forces alone at zero speeds and accelerations (the sign of Pinocchio's
    ``computeGeneralizedGravity``). With the wrist body's ``auxiliary`` u slots, the body
    follows its weld (``_common.welded_dynamics``)."""
    osim = opensim_module()
    matter = model.getMatterSubsystem()
    nu = state.getNU()
    none, zero_udot = osim.Vector(nu, 0.0), osim.Vector(nu, 0.0)
    matrix, residual = osim.Matrix(), osim.Vector()
    slots, auxiliary = list(slots), list(auxiliary)
    n = len(slots)
    mass, force = np.empty((len(q), n, n)), np.empty((len(q), n))
    for k, row in enumerate(q):
        set_row(row)
        state.updU().setToZero()
        model.realizeVelocity(state)
        matter.calcM(state, matrix)
        gravity = model.getGravityBodyForces(state)
        matter.calcResidualForceIgnoringConstraints(state, none, gravity, zero_udot, residual)
        full, generalized = matrix.to_numpy(), residual.to_numpy()
        if auxiliary:
            jac = weld_jacobian(model, state, auxiliary)
            mass[k], force[k] = welded_dynamics(full, generalized, jac, slots, auxiliary)
        else:
            mass[k], force[k] = full[np.ix_(slots, slots)], generalized[slots]
    return mass, force


def weld_jacobian(model, state, auxiliary_slots) -> np.ndarray:
    """The wrist body's weld's velocity Jacobian (rows, nu) at ``state``'s pose: the velocity
    errors (``getUErr``) at unit speeds, the rows that the auxiliary speeds (``auxiliary_slots``)
    move (the loops' rows do not). ``state``'s speeds are left at zero."""
    nu = state.getNU()
    columns = []
    for slot in range(nu):
        state.updU().setToZero()
        state.updU().set(slot, 1.0)
        model.realizeVelocity(state)
        columns.append(state.getUErr().to_numpy().copy())
    state.updU().setToZero()
    jac = np.array(columns).T
    rows = np.flatnonzero(np.any(jac[:, list(auxiliary_slots)] != 0.0, axis=1))
    return jac[rows]


@dataclass(eq=False)
class OpenSimEngine:
    """A loaded ``.osim`` model with cached Coordinate and Body handles."""

    path: Path
    model: Any  # opensim.Model
    state: Any  # working state, every coordinate unlocked
    coordinates: tuple[Any, ...]  # opensim.Coordinate for q1..q18
    locked: tuple[bool, ...]  # the file's <locked>, q1..q18
    bodies: dict[str, Any]  # body name -> opensim.Body (ground excluded)
    log: str  # warnings and errors logged while loading and assembling the default pose
    default_q: np.ndarray  # (18,) after initSystem's assembly
    default_constraint_errors: np.ndarray  # getQErr() of that state, the file's locks on
    default_state: Any  # a copy of that state (initSystem's), never modified
    name: str = "opensim"
    #: The auxiliary wrist coordinates (``physics.WRIST_COORDINATES`` order), or none.
    auxiliary: tuple[Any, ...] = ()

    def _set(self, state, row: np.ndarray) -> None:
        for coordinate, value in zip(self.coordinates, row, strict=True):
            coordinate.setValue(state, float(value), False)
        if self.auxiliary:
            values = physics.wrist_values(row)[0]
            for coordinate, value in zip(self.auxiliary, values, strict=True):
                coordinate.setValue(state, float(value), False)
        self.model.realizePosition(state)

    @functools.cached_property
    def auxiliary_speed_index(self) -> tuple[int, ...]:
        """The u slots of the auxiliary coordinates (empty without the wrist body)."""
        osim = opensim_module()
        state = osim.State(self.state)
        return tuple(speed_slot(state, c) for c in self.auxiliary)

    def link_poses(self, q) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every body (and ``"world"``) at coordinates ``q`` (N, 18)."""
        q = as_q(q)
        n = q.shape[0]
        poses = {name: np.zeros((n, 4, 4)) for name in self.bodies}
        for i, row in enumerate(q):
            self._set(self.state, row)
            for name, body in self.bodies.items():
                poses[name][i] = ground_pose(body, self.state)
        poses[GROUND_NAME] = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        return poses

    @functools.cached_property
    def speed_index(self) -> tuple[int, ...]:
        """The u slot of q1..q18 in OpenSim's state, probed with unit speeds: each
        Coordinate's ``setSpeedValue(1)`` on zero speeds must set one u slot and give
        qdot = u slot for slot, so that calcM's u order is the coordinates' rates (true of
        CustomJoints; a BallJoint's speeds are angular velocity). Raises ValueError if not."""
        osim = opensim_module()
        state = osim.State(self.state)
        out = []
        for name, coordinate in zip(COORDINATE_NAMES, self.coordinates, strict=True):
            state.updU().setToZero()
            coordinate.setSpeedValue(state, 1.0)
            self.model.realizeVelocity(state)
            u, qdot = state.getU().to_numpy(), state.getQDot().to_numpy()
            slots = np.flatnonzero(u)
            if len(slots) != 1 or u[slots[0]] != 1.0 or not np.array_equal(qdot, u):
                raise ValueError(f"coordinate {name}: its speed is not one u slot with "
                                 "qdot = u, so OpenSim's M is not in coordinate rates")  # fmt: skip
            out.append(int(slots[0]))
        if len(set(out)) != len(out):
            raise ValueError("two coordinates share one u slot")
        return tuple(out)

    @property
    def gravity(self) -> np.ndarray:
        """The model's gravity (3,) m/s^2 in ground, as the file sets it."""
        return self.model.getGravity().to_numpy().copy()

    def dynamics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """M (N, 18, 18) and g (N, 18) of the open tree (constraints ignored) at coordinates
        q (N, 18), rows and columns q1..q18, with the file's gravity; speeds zero.

        g is the residual ``calcResidualForceIgnoringConstraints`` of the gravity body forces
        alone at zero speeds and accelerations: the generalized force that holds the tree
        against gravity, the sign of Pinocchio's ``computeGeneralizedGravity``. The wrist
        body, if any, follows its weld (the loops stay open)."""
        return tree_dynamics(self.model, self.state, lambda row: self._set(self.state, row),
                             as_q(q), self.speed_index, self.auxiliary_speed_index)

    def constraint_errors(self, q) -> np.ndarray:
        """``State.getQErr()`` (N, k) at coordinates ``q`` (N, 18): k = 3 per PointConstraint,
        the position error of each loop closure (m) in ground."""
        q = as_q(q)
        rows = []
        for row in q:
            self._set(self.state, row)
            rows.append(self.state.getQErr().to_numpy().copy())
        return np.array(rows).reshape(q.shape[0], -1)

    def assemble_with_rails_locked(self, rails, guess_q) -> np.ndarray:
        """q (18,) that OpenSim's AssemblySolver finds with the rails (l1, l2, l3) locked at
        ``rails`` (m), starting from ``guess_q`` (18,): OpenSim's forward kinematics of the
        wrist. Raises SolverError when the assembly fails.

        Only the dependent coordinates (q9-q11, q15-q17) move, within their clamped ranges.
        Every other one is locked at its guessed value *and* given a CoordinateReference:
        OpenSim turns a locked coordinate with a reference into a fixed q of the Simbody
        Assembler (``lockQ``), while a locked one without is an extra constraint equation,
        with which the assembler stalls above 1e-10 for a few per cent of the wrist range.
        """
        rails = np.asarray(rails, dtype=float).reshape(-1)
        guess = as_q(guess_q)[0].copy()
        if rails.shape != (3,) or not np.all(np.isfinite(rails)):
            raise InputError(f"rails = {rails.tolist()}: expected three finite lengths (m)")
        for k, value in zip(RAIL_INDEX, rails, strict=True):
            low, high = self.coordinates[k].getRangeMin(), self.coordinates[k].getRangeMax()
            if not low - TRAVEL_TOLERANCE <= value <= high + TRAVEL_TOLERANCE:
                raise InputError(
                    f"{COORDINATE_NAMES[k]} = {value!r} m: outside its range {low!r} .. {high!r} m"
                )
        guess[RAIL_INDEX] = rails
        osim = opensim_module()
        state = osim.State(self.state)
        self._set(state, guess)  # values first: a locked coordinate refuses setValue
        references = osim.SimTKArrayCoordinateReference()
        for k, coordinate in enumerate(self.coordinates):
            fixed = k not in DEPENDENT_INDEX
            coordinate.setLocked(state, fixed)
            if fixed:
                constant = osim.Constant(float(guess[k]))
                references.push_back(osim.CoordinateReference(COORDINATE_NAMES[k], constant))
        solver = osim.AssemblySolver(self.model, references)
        solver.setAccuracy(ASSEMBLY_ACCURACY)
        try:
            solver.assemble(state)
        except RuntimeError as exc:
            given = ", ".join(f"l{i + 1}={v:.6g} m" for i, v in enumerate(rails))
            raise SolverError(f"OpenSim cannot assemble the wrist for {given}") from exc
        return np.array([c.getValue(state) for c in self.coordinates])


def load_model(path) -> tuple[Any, Any, str]:
    """(``osim.Model``, its state after ``initSystem``, what OpenSim logged) of the file
    ``path``; InputError when there is no file, ValidationFailed with OpenSim's reason when
    it cannot be loaded."""
    osim = opensim_module()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such .osim file")
    with captured_log() as sink:
        try:
            model = osim.Model(str(path))
            state = model.initSystem()
        except RuntimeError as exc:
            raise ValidationFailed(f"{path}: OpenSim cannot load it: "
                                   f"{exception_reason(exc)}") from exc  # fmt: skip
        log = sink.getString()
    return model, state, log


def load(path, meshes: bool = False) -> OpenSimEngine:
    """Load ``path`` with OpenSim and assemble its default pose (``initSystem``).

    ``meshes`` is accepted for the common signature and ignored: OpenSim resolves the
    file's meshes itself and logs a missing one (``OpenSimEngine.log``)."""
    del meshes
    osim = opensim_module()
    model, state, log = load_model(path)
    path = Path(path)
    coordinate_set = model.getCoordinateSet()
    missing = [name for name in COORDINATE_NAMES if not coordinate_set.contains(name)]
    if missing:
        raise ValidationFailed(f"{path}: no coordinate {', '.join(missing)} in the model")
    coordinates = tuple(coordinate_set.get(name) for name in COORDINATE_NAMES)
    auxiliary = tuple(coordinate_set.get(name) for name in physics.WRIST_COORDINATES
                      if coordinate_set.contains(name))  # fmt: skip
    if auxiliary and len(auxiliary) != len(physics.WRIST_COORDINATES):
        count = f"{len(auxiliary)} of {len(physics.WRIST_COORDINATES)}"
        raise ValidationFailed(f"{path}: the wrist body's coordinates are incomplete ({count})")
    locked = tuple(bool(c.getLocked(state)) for c in coordinates)
    default_q = np.array([c.getValue(state) for c in coordinates])
    default_errors = state.getQErr().to_numpy().copy()
    default_state = osim.State(state)
    for coordinate in coordinates:
        coordinate.setLocked(state, False)
    model.realizePosition(state)
    body_set = model.getBodySet()
    bodies = {body_set.get(i).getName(): body_set.get(i) for i in range(body_set.getSize())}
    return OpenSimEngine(
        path=path, model=model, state=state, coordinates=coordinates, locked=locked,
        bodies=bodies, log=log, default_q=default_q, default_constraint_errors=default_errors,
        default_state=default_state, auxiliary=auxiliary,
    )  # fmt: skip


def exception_reason(exc: Exception) -> str:
    """The informative line of an OpenSim exception: the first after "thrown at ...:"."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return (lines[1] if len(lines) > 1 else lines[0]) if lines else type(exc).__name__



# --------------------------------------------------------------------------------------
# What OpenSim keeps of a file.


#: The reprint's default pose (``initSystem``) must close the loops to this (m, getQErr).
RELOAD_CONSTRAINT = 1e-9
#: ... and put every body where the original's default pose does, within this (m for the
#: position, and for each entry of the rotation matrix): the reprint holds the same doubles
#: (17 digits), so its default pose is the original's to round-off (measured: 0, bit for bit).
RELOAD_POSE = 1e-12


def reprint_differences(source: OpenSimEngine | str | Path) -> list[str]:
    """Every value of a ``.osim`` file that OpenSim drops or changes.

    ``source`` is the file loaded by :func:`load` (validation passes the engine it has), or
    its path (loaded here). OpenSim prints the model back (``printToXML``); every element of
    the file is looked up in the reprint by its path (tags and ``name`` attributes) and its
    text compared: numbers as floats, exactly (OpenSim prints 17 digits), the rest as words.
    Then the reprint itself is loaded again (``Model`` + ``initSystem``, beside links to the
    original's folder entries so that its relative mesh paths resolve): it must log nothing
    the original does not, close its loops at its default pose (getQErr below
    ``RELOAD_CONSTRAINT``) and put every body where the original's default pose does
    (``RELOAD_POSE``). Returns one line per difference, ``where: what``; empty when
    everything survived.
    """
    engine = source if isinstance(source, OpenSimEngine) else load(source)
    path = engine.path
    original = etree.parse(str(path), SAFE_PARSER).getroot()
    with tempfile.TemporaryDirectory(prefix="meii-osim-") as tmp:
        reprinted = Path(tmp) / path.name
        _link_siblings(path, Path(tmp))
        with captured_log() as sink:
            try:
                engine.model.printToXML(str(reprinted))
            except RuntimeError as exc:
                raise ValidationFailed(f"{path}: OpenSim cannot print it: "
                                       f"{exception_reason(exc)}") from exc  # fmt: skip
            print_log = sink.getString()
        reprint = _elements_by_path(etree.parse(str(reprinted), SAFE_PARSER).getroot())
        differences = []
        for key, element in _elements_by_path(original).items():
            where = "/".join(f"{tag}[{name}]" if name else tag for tag, name, _ in key)
            if key not in reprint:
                differences.append(f"{where}: dropped by OpenSim")
            elif not _same_text(element.text, reprint[key].text) and len(element) == 0:
                differences.append(
                    f"{where}: wrote {element.text!r}, OpenSim kept {reprint[key].text!r}"
                )
        state = opensim_module().State(engine.default_state)
        engine.model.realizePosition(state)
        differences += reload_differences(reprinted, engine.model, state, engine.log + print_log)
    return differences


def reload_differences(reprinted, model, state, original_log: str = "") -> list[str]:
    """What is wrong with loading ``reprinted`` (OpenSim's reprint of ``model``) again: a
    load error, a warning that ``original_log`` does not have, a default pose that leaves
    the loops open or puts a body elsewhere than ``model`` in its default ``state``."""
    osim = opensim_module()
    name = Path(reprinted).name
    with captured_log() as sink:
        try:
            again = osim.Model(str(reprinted))
            again_state = again.initSystem()
        except RuntimeError as exc:
            return [f"reprint: OpenSim cannot load its own reprint {name}: {exception_reason(exc)}"]
        log = sink.getString()
    known = {line.strip() for line in original_log.splitlines()}
    out = [f"reprint log: OpenSim logged on loading the reprint again: {line.strip()}"
           for line in log.splitlines() if line.strip() and line.strip() not in known]  # fmt: skip
    errors = again_state.getQErr().to_numpy()
    worst = float(np.max(np.abs(errors))) if errors.size else 0.0
    if not worst < RELOAD_CONSTRAINT:
        out.append(f"reprint getQErr: the reprint's default pose leaves the loops open by "
                   f"{worst:.3e} m > {RELOAD_CONSTRAINT:g} m (getQErr)")  # fmt: skip
    bodies, again_bodies = model.getBodySet(), again.getBodySet()
    for i in range(bodies.getSize()):
        body = bodies.get(i)
        label = body.getName()
        if not again_bodies.contains(label):
            out.append(f"reprint body {label}: missing from the reprint")
            continue
        ours = ground_pose(body, state)
        theirs = ground_pose(again_bodies.get(label), again_state)
        position = float(np.linalg.norm(ours[:3, 3] - theirs[:3, 3]))
        rotation = float(np.max(np.abs(ours[:3, :3] - theirs[:3, :3])))
        if not (position <= RELOAD_POSE and rotation <= RELOAD_POSE):
            out.append(f"reprint body {label}: at the reprint's default pose it is "
                       f"{position:.3e} m and {rotation:.3e} (rotation entries) from the "
                       f"original's (> {RELOAD_POSE:g})")  # fmt: skip
    return out


def ground_pose(frame, state) -> np.ndarray:
    """The pose (4, 4) in ground of an OpenSim frame."""
    transform = frame.getTransformInGround(state)
    out = np.eye(4)
    out[:3, 3] = transform.p().to_numpy()
    rotation = transform.R()
    for r in range(3):
        for c in range(3):
            out[r, c] = rotation.get(r, c)
    return out


def _link_siblings(path: Path, folder: Path) -> None:
    """Symbolic links in ``folder`` to every entry beside ``path`` (its meshes/ folder),
    so that a reprint written in ``folder`` finds what the original refers to relatively."""
    for entry in path.parent.iterdir():
        if entry.name == path.name:
            continue
        with contextlib.suppress(OSError):  # no links (some filesystems): warnings show it
            (folder / entry.name).symlink_to(entry.resolve(), entry.is_dir())


def _elements_by_path(root: etree._Element) -> dict[tuple, etree._Element]:
    """Every element keyed by its path: (tag, name, index among same-named siblings)."""
    out: dict[tuple, etree._Element] = {}

    def visit(element: etree._Element, prefix: tuple) -> None:
        seen: dict[tuple, int] = {}
        for child in element:
            if not isinstance(child.tag, str):  # comments
                continue
            ident = (child.tag, child.get("name"))
            seen[ident] = seen.get(ident, -1) + 1
            key = prefix + ((*ident, seen[ident]),)
            out[key] = child
            visit(child, key)

    visit(root, ())
    return out


def _same_text(ours: str | None, theirs: str | None) -> bool:
    a, b = (ours or "").split(), (theirs or "").split()
    if len(a) != len(b):
        return False
    try:
        return bool(np.array_equal(np.array(a, dtype=float), np.array(b, dtype=float)))
    except ValueError:
        return a == b


__all__ = [
    "OpenSimEngine", "captured_log", "exception_reason", "ground_pose", "load", "load_model",
    "opensim_module", "reload_differences", "reprint_differences", "speed_slot", "tree_dynamics",
    "weld_jacobian",
]  # fmt: skip
