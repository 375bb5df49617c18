"""Kinematic compatibility: the exo and the arm moved together through the cuffs.

Forward: the exo is driven through its range (elbow q6, forearm q8, wrist alpha and beta, one
at a time from the neutral pose) with the human arm passive: at each pose the arm settles
where the cuffs' springs store the least energy (their static equilibrium, gravity aside),
and the human's joint angles are compared with what the exo's anatomical coordinates say
through the mapping of the report (``human = zero + sign * exo``). Reverse: the human's
coordinates are driven, and the exo (q6, q8, alpha, beta, xc) follows.

The springs are the cuffs' BushingForces: translational stiffness on the offset of the two
cuff frames, rotational stiffness on their relative rotation vector (OpenSim's bushing uses
X-Y-Z angles, equal to second order). The arm moves by the product of exponentials of its
measured screws (``HumanArm.body_poses``), the exo by its own joints and the RPS solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from meii_model.commands.coupling.assemble import CuffPlacement
from meii_model.commands.coupling.exo import ExoAxes, wrist_q
from meii_model.commands.coupling.human import HumanArm
from meii_model.commands.coupling.options import ROLES
from meii_model.kinematics.serial import COORDINATE_INDEX

#: The exo's anatomical coordinates, in the order of ROLES.
EXO_VARIABLES = ("elbow_flexion", "forearm_pronation", "alpha", "beta")
SEGMENT_OF_CUFF = {"upper_arm": "upper_arm", "forearm": "forearm", "handle": "hand"}


@dataclass(eq=False)
class Pair:
    """The coupled pair: exo, arm, cuffs, and the mapping between their coordinates."""

    exo: ExoAxes
    human: HumanArm
    frame0: np.ndarray
    cuffs: tuple[CuffPlacement, ...]
    signs: dict[str, int]  # role -> sign of the mapping

    def exo_reference(self) -> np.ndarray:
        s = self.exo.model.subject
        return np.array([s.elbow_flexion, s.forearm_pronation, self.exo.alpha, self.exo.beta])

    def human_reference(self) -> np.ndarray:
        return np.array([self.human.coordinates[r].reference for r in ROLES])

    def exo_poses(self, anatomical: np.ndarray, xc: float) -> dict[str, np.ndarray]:
        q = self.exo.q0.copy()
        q[COORDINATE_INDEX["elbow_flexion"]] = anatomical[0]
        q[COORDINATE_INDEX["forearm_pronation"]] = anatomical[1]
        q[8:17] = wrist_q(self.exo.model, anatomical[2], anatomical[3], xc)
        poses = {k: v[0].copy() for k, v in self.exo.model.link_poses(q).items()}
        for pose in poses.values():
            pose[:3, 3] += self.frame0
        return poses

    def human_poses(self, angles: np.ndarray) -> dict[str, np.ndarray]:
        deltas = dict(zip(ROLES, angles - self.human_reference(), strict=True))
        return self.human.body_poses(deltas)

    def deflections(self, exo_poses, human_poses) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per cuff: (translation m, rotation vector rad) of the human's cuff frame in the
        exo's."""
        out = []
        for cuff in self.cuffs:
            one = exo_poses[cuff.exo_body] @ cuff.in_exo
            two = human_poses[SEGMENT_OF_CUFF[cuff.name]] @ cuff.in_human
            rel = np.linalg.inv(one) @ two
            out.append((rel[:3, 3].copy(), _rotation_vector(rel[:3, :3])))
        return out

    def spring_residuals(self, exo_poses, human_poses) -> np.ndarray:
        parts = []
        for cuff, (shift, turn) in zip(self.cuffs, self.deflections(exo_poses, human_poses),
                                       strict=True):  # fmt: skip
            parts += [math.sqrt(cuff.cuff.translational_stiffness) * shift,
                      math.sqrt(cuff.cuff.rotational_stiffness) * turn]  # fmt: skip
        return np.concatenate(parts)

    def loads(self, exo_poses, human_poses) -> dict[str, tuple[float, float]]:
        """Per cuff: (force N, torque N m) magnitudes of the spring."""
        return {
            cuff.name: (cuff.cuff.translational_stiffness * float(np.linalg.norm(shift)),
                        cuff.cuff.rotational_stiffness * float(np.linalg.norm(turn)))
            for cuff, (shift, turn) in zip(self.cuffs, self.deflections(exo_poses, human_poses),
                                           strict=True)
        }  # fmt: skip

    def mapped(self, exo_anatomical: np.ndarray) -> np.ndarray:
        """The human's angles the mapping predicts for the exo's anatomical coordinates."""
        signs = np.array([self.signs[r] for r in ROLES])
        return self.human_reference() + signs * (exo_anatomical - self.exo_reference())


def _rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation well short of 180 deg (a cuff's small deflection);
    scipy's general conversion costs ten times as much here."""
    skew = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rot) - 1.0) / 2.0)))
    if angle > 3.0:
        return Rotation.from_matrix(rot).as_rotvec()
    return skew * (0.5 if angle < 1e-8 else angle / (2.0 * math.sin(angle)))


def _human_bounds(human: HumanArm):
    lower = np.array([human.coordinates[r].lower for r in ROLES])
    upper = np.array([human.coordinates[r].upper for r in ROLES])
    return lower, upper


def human_follows(pair: Pair, exo_anatomical: np.ndarray, start: np.ndarray):
    """The arm's equilibrium (4 angles) with the exo held at ``exo_anatomical``."""
    exo_poses = pair.exo_poses(exo_anatomical, pair.exo.xc)
    lower, upper = _human_bounds(pair.human)
    result = least_squares(
        lambda a: pair.spring_residuals(exo_poses, pair.human_poses(a)),
        np.clip(start, lower, upper), bounds=(lower, upper), xtol=1e-10, ftol=1e-12,
    )  # fmt: skip
    return result.x, pair.loads(exo_poses, pair.human_poses(result.x))


def exo_follows(pair: Pair, human_angles: np.ndarray, start: np.ndarray):
    """The exo's equilibrium (q6, q8, alpha, beta, xc) with the arm held at ``human_angles``."""
    human_poses = pair.human_poses(human_angles)
    model = pair.exo.model
    lim = {n: (model.coordinate(n).lower, model.coordinate(n).upper)
           for n in ("elbow_flexion", "forearm_pronation")}  # fmt: skip
    wrist = math.radians(WRIST_FOLLOW_DEG)
    lower = np.array([lim["elbow_flexion"][0], lim["forearm_pronation"][0], -wrist, -wrist,
                      XC_FOLLOW[0]])  # fmt: skip
    upper = np.array([lim["elbow_flexion"][1], lim["forearm_pronation"][1], wrist, wrist,
                      XC_FOLLOW[1]])  # fmt: skip

    def fun(x):
        return pair.spring_residuals(pair.exo_poses(x[:4], x[4]), human_poses)

    result = least_squares(fun, np.clip(start, lower, upper), bounds=(lower, upper),
                           xtol=1e-10, ftol=1e-12)  # fmt: skip
    x = result.x
    return x, pair.loads(pair.exo_poses(x[:4], x[4]), human_poses)


def sweep(reference: np.ndarray, spans_deg: dict[int, tuple[float, float]], count: int):
    """Poses moving one coordinate at a time from ``reference`` over ``spans_deg``."""
    poses = []
    for index, (low, high) in spans_deg.items():
        for value in np.linspace(math.radians(low), math.radians(high), count):
            pose = reference.copy()
            pose[index] = reference[index] + value
            poses.append((index, pose))
    return poses


#: Default sweeps (deg, about the neutral): the exo's range of motion, kept clear of the
#: hardware stops (elbow -90 .. 0 of Table 4 as offsets from the neutral elbow).
EXO_SPANS = {0: (-60.0, 0.0), 1: (-60.0, 60.0), 2: (-10.0, 10.0), 3: (-10.0, 10.0)}
HUMAN_SPANS = {0: (-60.0, 0.0), 1: (-40.0, 40.0), 2: (-8.0, 8.0), 3: (-8.0, 8.0)}
#: Where the exo's wrist may go when it follows the arm: the part of the workspace its rails
#: reach around the neutral ring position (deg; m).
WRIST_FOLLOW_DEG = 12.0
XC_FOLLOW = (0.09, 0.105)


def _stats(errors: list[np.ndarray]) -> dict[str, dict[str, float]]:
    arr = np.degrees(np.array(errors))
    return {role: {"rms_deg": float(np.sqrt(np.mean(arr[:, i] ** 2))),
                   "worst_deg": float(np.max(np.abs(arr[:, i])))}
            for i, role in enumerate(ROLES)}  # fmt: skip


def _worst_loads(loads: list[dict[str, tuple[float, float]]]) -> dict[str, dict[str, float]]:
    return {name: {"max_force_n": max(item[name][0] for item in loads),
                   "max_torque_nm": max(item[name][1] for item in loads)}
            for name in loads[0]}  # fmt: skip


def analyse(pair: Pair, count: int = 5) -> dict:
    """Both directions over the sweeps; RMS and worst angle difference per DOF, and the
    largest cuff force and torque."""
    forward_errors, forward_loads = [], []
    start = pair.human_reference()
    for _, exo_pose in sweep(pair.exo_reference(), EXO_SPANS, count):
        angles, loads = human_follows(pair, exo_pose, start)
        forward_errors.append(angles - pair.mapped(exo_pose))
        forward_loads.append(loads)
    reverse_errors, reverse_loads = [], []
    exo_start = np.array([*pair.exo_reference(), pair.exo.xc])
    for _, human_pose in sweep(pair.human_reference(), HUMAN_SPANS, count):
        x, loads = exo_follows(pair, human_pose, exo_start)
        reverse_errors.append(pair.mapped(x[:4]) - human_pose)
        reverse_loads.append(loads)
    return {
        "forward": {"driven": "exo", "poses": len(forward_errors),
                    "human_minus_mapped_exo": _stats(forward_errors),
                    "cuffs": _worst_loads(forward_loads)},
        "reverse": {"driven": "human", "poses": len(reverse_errors),
                    "mapped_exo_minus_human": _stats(reverse_errors),
                    "cuffs": _worst_loads(reverse_loads)},
    }  # fmt: skip
