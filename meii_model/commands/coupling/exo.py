"""The exo's axes in the world: elbow (q6), forearm (q8), and the wrist's alpha and beta.

Everything comes from the model's joints (``RobotModel.link_poses``) and the RPS solver; the
wrist's two anatomical axes are the screws of the ring's motion relative to the wrist base
(frame 5) when alpha or beta changes at fixed xc (Eq. 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meii_model.commands.coupling.geometry import Axis, screw_axis
from meii_model.kinematics.rps import solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.robot.model import RobotModel

STEP = 1e-6
#: The bodies each cuff joins on the exo's side: the upper arm (frame 3), the forearm
#: (frame 4, which does not turn with q8, as the ulna does not turn with pronation), and the
#: handle (frame 14).
CUFF_BODIES = {"upper_arm": "upper_arm", "forearm": "forearm", "handle": "handle"}


def wrist_q(model: RobotModel, alpha: float, beta: float, xc: float) -> np.ndarray:
    """q9..q17 (9,) of the wrist pose (alpha, beta, xc) (rad, rad, m)."""
    sol = solve_rps([alpha, beta, xc], params=model.params)
    return serial_from_rps(sol.q, model.params)[0]


@dataclass(eq=False)
class ExoAxes:
    """The exo of one arm with its wrist at a fixed pose: q -> world axes."""

    model: RobotModel
    alpha: float
    beta: float
    xc: float

    def __post_init__(self) -> None:
        self.q0 = self.model.default_q.copy()
        self.q0[8:17] = wrist_q(self.model, self.alpha, self.beta, self.xc)
        self.wrist_axes = {}  # in frame 5
        for name, index in (("alpha", 0), ("beta", 1)):
            ends = []
            for sign in (-1.0, 1.0):
                pose = np.array([self.alpha, self.beta, self.xc])
                pose[index] += sign * STEP
                q = self.q0.copy()
                q[8:17] = wrist_q(self.model, *pose)
                poses = self.model.link_poses(q)
                ends.append(np.linalg.inv(poses["wrist_base"][0]) @ poses["wrist_ring"][0])
            self.wrist_axes[name] = screw_axis(ends[0], ends[1])
        self._joints = {j.name: j for j in self.model.joints}

    def q(self, values: dict[str, float]) -> np.ndarray:
        q = self.q0.copy()
        for name, value in values.items():
            q[COORDINATE_INDEX[name]] = value
        return q

    def poses(self, values: dict[str, float]) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in self.model.link_poses(self.q(values)).items()}

    def joint_axis(self, poses: dict[str, np.ndarray], name: str) -> Axis:
        joint = self._joints[name]
        frame = poses[joint.parent] @ joint.origin
        return Axis(frame[:3, :3] @ joint.axis, frame[:3, 3].copy())

    def axes(self, poses: dict[str, np.ndarray]) -> dict[str, Axis]:
        """Elbow, forearm, wrist flexion (alpha) and deviation (beta) axes in the world."""
        base = poses["wrist_base"]
        return {
            "elbow": self.joint_axis(poses, "elbow_flexion"),
            "pro_sup": self.joint_axis(poses, "forearm_pronation"),
            "wrist_flexion": self.wrist_axes["alpha"].transformed(base),
            "wrist_deviation": self.wrist_axes["beta"].transformed(base),
        }

    def grip(self, poses: dict[str, np.ndarray]) -> np.ndarray:
        """Where the hand grips: the point of the handle's long axis (y14 through frame 14's
        origin) nearest the ring's centre line (x13): the handle runs across the palm, whose
        centre lies on the forearm's long axis."""
        handle, ring = poses["handle"], poses["wrist_ring"]
        long_axis = Axis(handle[:3, 1].copy(), handle[:3, 3].copy())
        return long_axis.closest_point(Axis(ring[:3, 0].copy(), ring[:3, 3].copy()))

    def grip_in_handle(self, poses: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`grip` in the handle's frame."""
        handle = poses["handle"]
        return handle[:3, :3].T @ (self.grip(poses) - handle[:3, 3])


def exo_axes(model: RobotModel) -> ExoAxes:
    subject = model.subject
    return ExoAxes(model, subject.wrist_flexion, subject.wrist_deviation, model.neutral_xc)
