"""Consistent joint states for ROS: five inputs in, all 18 coordinates out, through the solver.

A joint-state publisher that moves every URDF joint on its own breaks the wrist's closed
loops: the slider rotations q9-q11 and the bearing angles q15-q17 are set by the rails
(Table 6, "dependent"). :class:`JointStateSolver` takes the five actuated joints (elbow
q6, forearm q8 and the rails l1-l3, q12-q14: forward kinematics by Newton-Raphson) or the
elbow, the forearm and the wrist's anatomical alpha, beta, xc (closed-form inverse), solves
the RPS wrist (Eq. 4, :func:`~meii_model.kinematics.rps.solve_rps`) and maps it to q9..q17
(:func:`~meii_model.kinematics.serial_map.serial_from_rps`); the passive coordinates keep
the build's settings. SI units: rad and m.

The ROS 2 node of the description package (``scripts/joint_states_node.py``) is a thin
rclpy shell around :class:`CommandState`; everything it computes is here, testable without
ROS. The package carries this module's definitions, and the solver's under them, in its
``scripts/meii_joint_states.py`` (:mod:`.solver_source`), so that it runs without
meii_model: the definitions here must keep to numpy and the standard library. The package's
``config/joint_states.json`` (:func:`config_dict`) carries the build's coordinates, so that
the node publishes the subject's passive settings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meii_model.errors import InputError, SolverError
from meii_model.kinematics.rps import FORWARD, INVERSE, solve_rps
from meii_model.kinematics.serial import COORDINATES, PRISMATIC
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import DEFAULT, Params

CONFIG_NAME = "joint_states.json"
CONFIG_VERSION = "1.0"
ELBOW, FOREARM = "elbow_flexion", "forearm_pronation"
#: Input names, SI units. "actuated": the five motors' joints (q6, q8, q12-q14).
ACTUATED = (ELBOW, FOREARM, "rail1_translation", "rail2_translation", "rail3_translation")
#: "anatomical": elbow, forearm and the wrist ring's alpha, beta (rad) and xc (m).
ANATOMICAL = (ELBOW, FOREARM, "alpha", "beta", "xc")
INPUTS = {"actuated": ACTUATED, "anatomical": ANATOMICAL}
_GIVEN = {"actuated": FORWARD, "anatomical": INVERSE}
#: A coordinate this far outside its range (rad or m) is still in range: round-off.
RANGE_TOLERANCE = 1e-12


def config_dict(model) -> dict:
    """The node's configuration for ``model``: its coordinates (name, type, role, range,
    default, SI) and the neutral pose in both input forms."""
    default = model.default_q
    neutral = {
        "actuated": {name: float(default[q - 1]) for name, q in zip(ACTUATED, (6, 8, 12, 13, 14),
                                                                     strict=True)},
        "anatomical": {ELBOW: float(default[5]), FOREARM: float(default[7]),
                       "alpha": float(model.subject.wrist_flexion),
                       "beta": float(model.subject.wrist_deviation),
                       "xc": float(model.neutral_xc)},
    }  # fmt: skip
    return {
        "format_version": CONFIG_VERSION,
        "arm": model.arm,
        "robot_name": model.robot_name,
        "units": {"revolute": "rad", "prismatic": "m"},
        "coordinates": [
            {"q": c.q, "name": c.name, "type": c.kind, "role": c.role,
             "range": [float(c.lower), float(c.upper)], "default": float(c.default)}
            for c in model.coordinates
        ],  # fmt: skip
        "neutral": neutral,
    }


def config_bytes(model) -> bytes:
    """:func:`config_dict` as JSON: sorted keys, indent 2, final newline (reproducible)."""
    text = json.dumps(config_dict(model), sort_keys=True, indent=2, allow_nan=False)
    return (text + "\n").encode("utf-8")


@dataclass(frozen=True)
class JointStateSolver:
    """The coordinates of one build (q1..q18 in order) and the solver that fills them."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    defaults: np.ndarray
    neutral: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    params: Params = DEFAULT

    @classmethod
    def from_config(cls, data: Mapping, params: Params = DEFAULT) -> JointStateSolver:
        """From :func:`config_dict`'s layout; InputError naming what does not fit Table 6."""
        try:
            entries = sorted(data["coordinates"], key=lambda e: int(e["q"]))
            qs = [int(e["q"]) for e in entries]
            names = tuple(str(e["name"]) for e in entries)
            ranges = np.array([[float(v) for v in e["range"]] for e in entries])
            defaults = np.array([float(e["default"]) for e in entries])
            roles = [(str(e["type"]), str(e["role"])) for e in entries]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{CONFIG_NAME}: coordinates: {exc!r} (each needs q, name, "
                             "type, role, range [lo, hi], default)") from None  # fmt: skip
        if qs != list(range(1, 19)):
            raise InputError(f"{CONFIG_NAME}: coordinates q = {qs}; expected q1..q18 once each")
        for (kind, role), paper in zip(roles, COORDINATES, strict=True):
            if (kind, role) != (paper.kind, paper.role):
                raise InputError(f"{CONFIG_NAME}: q{paper.q} is {role} {kind}; Table 6 has "
                                 f"{paper.role} {paper.kind}")  # fmt: skip
        return cls(names, ranges[:, 0], ranges[:, 1], defaults,
                   dict(data.get("neutral", {})), params)  # fmt: skip

    @classmethod
    def from_model(cls, model) -> JointStateSolver:
        return cls.from_config(config_dict(model), model.params)

    @classmethod
    def from_file(cls, path: str | Path) -> JointStateSolver:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"{path}: cannot read the joint-state configuration ({exc})") from None
        return cls.from_config(data)

    def solve(self, values: Sequence[float], mode: str = "actuated") -> np.ndarray:
        """q1..q18 (18,) from the five inputs of ``mode`` (``INPUTS[mode]`` order, SI).
        SolverError when the wrist cannot take the pose or a coordinate leaves its range."""
        if mode not in INPUTS:
            raise InputError(f"mode {mode!r}: allowed values are {', '.join(INPUTS)}")
        values = np.asarray(values, dtype=float)
        if values.shape != (5,) or not np.all(np.isfinite(values)):
            raise InputError(f"{mode} inputs {values.tolist()}: expected 5 finite numbers "
                             f"({', '.join(INPUTS[mode])})")  # fmt: skip
        sol = solve_rps(values[2:5], _GIVEN[mode], params=self.params)  # one pose: raises
        q = self.defaults.copy()
        q[5], q[7] = values[0], values[1]
        q[8:17] = serial_from_rps(sol.q, self.params)[0]
        outside = (q < self.lower - RANGE_TOLERANCE) | (q > self.upper + RANGE_TOLERANCE)
        if np.any(outside):
            i = int(np.flatnonzero(outside)[0])
            unit = "m" if COORDINATES[i].kind == PRISMATIC else "rad"
            raise SolverError(f"{self.names[i]} (q{i + 1}) = {q[i]:.6g} {unit} is outside "
                              f"{self.lower[i]:.6g} .. {self.upper[i]:.6g} {unit}")  # fmt: skip
        return q


class CommandState:
    """What the node publishes: the last consistent pose, updated by commands.

    A command names some of the mode's inputs (a ``sensor_msgs/JointState`` with those
    names); the others keep their values. A command the wrist cannot take is refused and
    the last consistent state stays: the published states never break the loops.
    """

    def __init__(self, solver: JointStateSolver, mode: str = "actuated") -> None:
        if mode not in INPUTS:
            raise InputError(f"mode {mode!r}: allowed values are {', '.join(INPUTS)}")
        self.solver = solver
        self.mode = mode
        neutral = solver.neutral.get(mode)
        if neutral is None:
            raise InputError(f"{CONFIG_NAME}: no neutral pose for {mode!r}")
        self.inputs = {name: float(neutral[name]) for name in INPUTS[mode]}
        self.q = solver.solve([self.inputs[n] for n in INPUTS[mode]], mode)

    def command(self, names: Sequence[str], positions: Sequence[float]) -> str | None:
        """Apply a command; None when taken, else why it was refused (the state unchanged)."""
        if len(names) != len(positions):
            return f"{len(names)} names but {len(positions)} positions"
        unknown = [n for n in names if n not in self.inputs]
        if unknown:
            return (f"unknown input {unknown[0]!r}; the {self.mode} inputs are "
                    f"{', '.join(INPUTS[self.mode])}")  # fmt: skip
        wanted = dict(self.inputs)
        for name, value in zip(names, positions, strict=True):
            if not math.isfinite(float(value)):
                return f"{name} = {value}: not a finite number"
            wanted[name] = float(value)
        try:
            q = self.solver.solve([wanted[n] for n in INPUTS[self.mode]], self.mode)
        except (SolverError, InputError) as exc:
            return str(exc)
        self.inputs, self.q = wanted, q
        return None

    def joint_state(self) -> tuple[tuple[str, ...], list[float]]:
        """The 18 URDF joint names (q1..q18) and their positions (rad, m)."""
        return self.solver.names, [float(v) for v in self.q]


__all__ = [
    "ACTUATED", "ANATOMICAL", "CONFIG_NAME", "INPUTS", "CommandState", "JointStateSolver",
    "config_bytes", "config_dict",
]  # fmt: skip
