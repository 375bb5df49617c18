"""A full OpenSim states file for a motion: every coordinate's value and speed.

OpenSim's ``StatesTrajectory.createFromStatesTable`` and ``AnalyzeTool`` need every state
variable; a ``.mot`` holds values only. :func:`motion_speeds` gives the speeds:

- q6, q8 and the three RPS variables the recording gives (the rails l1-l3 from encoders,
  or alpha, beta, xc from anatomical input) by the Savitzky-Golay differentiator
  (:mod:`meii_model.commands.motion.derivatives`);
- every other RPS rate from the velocity map, ``q'_dot = rho*(q') q*_dot`` (Eq. 12), and
  q9-q17's rates from it (``velocities.serial_velocity_map``, the derivative of
  ``serial_from_rps``);
- the passive (locked) coordinates at their values, speed 0.

- the auxiliary wrist coordinates (a build with the wrist body: ``ModelInfo.auxiliary``) at
  the RPS variables and their rates from the same map, which keeps its weld closed.

The speeds are therefore consistent with the loops (the PointConstraints' velocity errors
vanish to round-off) and the values close them: OpenSim needs no reassembly of these states.
Columns are named by OpenSim's state paths, ``/jointset/<joint>/<coordinate>/value`` and
``.../speed``, q1..q18 and then the auxiliary coordinates; :func:`write_states` writes them
(SI units, ``inDegrees=no``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meii_model.commands.motion.derivatives import DEFAULT_WINDOW, differentiate
from meii_model.commands.motion.model_info import ModelInfo
from meii_model.commands.motion.mot_format import write_mot, write_mot_blocks
from meii_model.kinematics.rps import VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.kinematics.velocities import serial_rates
from meii_model.params import DEFAULT, Params

#: q6 and q8 (0-based indices): differentiated directly.
SERIAL_MEASURED = (5, 7)
def motion_speeds(
    time: np.ndarray, q: np.ndarray, given: tuple[str, ...], info: ModelInfo,
    params: Params = DEFAULT, window: int = DEFAULT_WINDOW,
) -> np.ndarray:  # fmt: skip
    """Speeds (N, 18 + auxiliary) of the motion ``q`` (N, 18) at ``time`` (N,): see the module
    docstring. ``given`` names the three RPS variables the recording set (``FORWARD`` or
    ``INVERSE``)."""
    q = np.asarray(q, dtype=float)[:, :18]
    u = np.zeros((q.shape[0], 18))
    measured = list(SERIAL_MEASURED)
    u[:, measured] = differentiate(time, q[:, measured], window)[0]
    qp = rps_from_serial(q[:, 8:17], params)
    columns = [VARIABLE_INDEX[name] for name in given]
    given_dot = differentiate(time, qp[:, columns], window)[0]
    qp_dot = np.einsum("nij,nj->ni", velocity_map(qp, given, params), given_dot)
    u[:, 8:17] = serial_rates(qp, qp_dot, params)
    locked = np.array([c.role == "passive" for c in info.coordinates])
    u[:, locked] = 0.0
    if info.auxiliary:
        from meii_model.robot.physics import WRIST_VARIABLES  # here: the model is heavy

        u = np.concatenate([u, qp_dot[:, [VARIABLE_INDEX[v] for v in WRIST_VARIABLES]]], axis=1)
    return u


def auxiliary_values(q: np.ndarray, info: ModelInfo) -> np.ndarray:
    """The auxiliary coordinates (N, 6 or 0) of the motion ``q`` (N, 18)."""
    q = np.asarray(q, dtype=float)
    if not info.auxiliary:
        return np.zeros((q.shape[0], 0))
    from meii_model.robot.physics import wrist_values  # here: the model is heavy

    return wrist_values(q)


def speed_blocks(frames, count: int, given: tuple[str, ...], info: ModelInfo,
                 params: Params = DEFAULT, rows: int = 65_536, window: int = DEFAULT_WINDOW):
    """(rows, 1 + 2 k) tables of time, values and speeds of a motion too long to
    hold (k = 18 and the auxiliary coordinates), block by block: ``frames(start, stop)``
    gives the time, q1..q18 (and the auxiliary values) of those frames of ``count``. Each
    block is differentiated with the ``window // 2`` frames on either side (a sample's fit
    uses only its window), so the speeds are those :func:`motion_speeds` gives for the whole
    motion."""
    half = window // 2
    step = max(rows, window)
    for start in range(0, count, step):
        stop = min(count, start + step)
        if count - stop < window:  # the last block takes the remainder: never a short one
            stop = count
        lo, hi = max(0, start - half), min(count, stop + half)
        table = frames(lo, hi)
        q = table[:, 1:19]
        u = motion_speeds(table[:, 0], q, given, info, params, window)
        part = slice(start - lo, stop - lo)
        values = np.concatenate([table[part, :19], auxiliary_values(q[part], info)], axis=1)
        yield np.concatenate([values, u[part]], axis=1)
        if stop == count:
            return


def state_labels(info: ModelInfo, joints: dict[str, str]) -> list[str]:
    """OpenSim state paths: every coordinate's value, then every speed (q1..q18 order, then
    the auxiliary coordinates)."""
    paths = [f"/jointset/{joints[name]}/{name}" for name in info.columns]
    return [f"{p}/value" for p in paths] + [f"{p}/speed" for p in paths]


def osim_joint_names() -> dict[str, str]:
    """Coordinate name -> the .osim joint that owns it (the writer's merged joints; the
    wrist body's CustomJoint owns the auxiliary coordinates)."""
    from meii_model.robot.model import build_model
    from meii_model.robot.physics import WRIST_BODY, WRIST_COORDINATES
    from meii_model.writers.osim import osim_joints

    out = dict.fromkeys(WRIST_COORDINATES, WRIST_BODY)
    for joint in osim_joints(build_model("right")):
        for motion in joint.motions:
            out[motion.coordinate] = joint.name
    return out


def write_states_blocks(path: str | Path, blocks, rows: int, ranges, info: ModelInfo,
                        metadata: dict[str, str] | None = None, option: str = "--states",
                        folders=()) -> Path:  # fmt: skip
    """:func:`write_states` of the tables :func:`speed_blocks` yields (``blocks()``), ``rows``
    in all, whose columns span ``ranges``: the same bytes, in bounded memory (never inside
    one of the input ``folders``)."""
    labels = state_labels(info, osim_joint_names())
    return write_mot_blocks(path, blocks, rows, ranges, labels, metadata, None, option,
                            folders=folders)  # fmt: skip


def write_states(
    path: str | Path, time: np.ndarray, q: np.ndarray, u: np.ndarray, info: ModelInfo,
    metadata: dict[str, str] | None = None, option: str = "--states",
) -> Path:  # fmt: skip
    """Write the states file atomically: the values of q1..q18 (``q`` (N, 18)) and of the
    auxiliary coordinates (from them), and the speeds ``u`` (:func:`motion_speeds`)."""
    q = np.asarray(q, dtype=float)[:, :18]
    values = np.concatenate([q, auxiliary_values(q, info), u], axis=1)
    labels = state_labels(info, osim_joint_names())
    return write_mot(path, time, values, labels, metadata, None, option)


__all__ = [
    "auxiliary_values", "motion_speeds", "osim_joint_names", "speed_blocks",
    "state_labels", "write_states", "write_states_blocks",
]  # fmt: skip
