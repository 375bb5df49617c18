"""Every Table 7 frame's pose, in every pair of sources, at every configuration.

For each pair (reference kinematics, URDF in yourdfpy / Pinocchio / MuJoCo, the expanded
xacro in yourdfpy, the .osim in OpenSim) two rows: the position error |p_a - p_b| (m) and
the rotation error, the angle of R_a^T R_b (rad), each the worst over frames and
configurations. A failure names the frame, its link, the joints that place it (the first
wrong frame along the chain points at the culprit) and the worst configuration.

Where the .osim and the MJCF carry the auxiliary wrist body (``physics.wrist_body``), its
coordinates set to the RPS variables of each configuration put it on the ring: its frame must
be the ring's frame moved to the RPS ring centre, in each engine, to the same tolerances.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from meii_model.kinematics.serial import FRAME_LINK, FRAME_PARENT, FRAMES, joint_chain
from meii_model.params import DEFAULT
from meii_model.validate import tolerances
from meii_model.validate.context import REFERENCE, Context, PoseSource
from meii_model.validate.report import CheckResult, Failure
from meii_model.writers.manifest import frame_key

GROUP = "poses"


def rotation_angle(ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """Angle (rad) of R_a^T R_b for rotations (..., 3, 3).

    atan2(|vee(R - R^T)|, tr R - 1) (= atan2(2 sin t, 2 cos t)) is accurate at every
    angle; arccos((tr R - 1) / 2) would lose half the digits near 0 (1.5e-8 rad floor).
    """
    r = np.swapaxes(ra, -1, -2) @ rb
    vee = np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        axis=-1,
    )
    return np.arctan2(np.linalg.norm(vee, axis=-1), np.trace(r, axis1=-2, axis2=-1) - 1.0)


def pose_errors(a: dict[str, np.ndarray], b: dict[str, np.ndarray], frames: list[str]):
    """Position (N, F) and rotation (N, F) errors over the given frame labels."""
    ta = np.stack([a[f] for f in frames], axis=1)
    tb = np.stack([b[f] for f in frames], axis=1)
    position = np.linalg.norm(ta[..., :3, 3] - tb[..., :3, 3], axis=-1)
    rotation = rotation_angle(ta[..., :3, :3], tb[..., :3, :3])
    return position, rotation


def placing_joints(label: str) -> list[str]:
    """The joints between frame ``label``'s parent frame and it (helper links crossed)."""
    if label not in FRAME_PARENT:
        return []
    by_child = {j.child: j for j in joint_chain(DEFAULT.kin)}
    stop = FRAME_LINK[FRAME_PARENT[label]]
    names, link = [], FRAME_LINK[label]
    while link != stop and link in by_child:
        names.append(by_child[link].name)
        link = by_child[link].parent
    return names[::-1]


def _files(*sources: PoseSource) -> str:
    return ", ".join(s.file for s in sources if s.key != REFERENCE)


def _short(source: PoseSource) -> str:
    return REFERENCE if source.key == REFERENCE else source.key


def _frame_text(ctx: Context, source: PoseSource, label: str) -> str:
    link = FRAME_LINK[label] if source.key == REFERENCE else ctx.frame_link(source, label)
    joints = ", ".join(placing_joints(label)) or "none"
    return f"frame {label} (link {link}; placed by joint {joints})"


def _pair_result(ctx, a: PoseSource, b: PoseSource, quantity: str, errors, frames, tol, unit):
    """One row: ``errors`` (N, F) of one quantity between sources a and b."""
    errors = np.where(np.isnan(errors), np.inf, errors)  # NaN from an engine: a failure
    worst_k = np.argmax(errors, axis=0)  # the worst configuration of each frame
    worst = errors[worst_k, np.arange(len(frames))]
    per_frame = {label: {"worst": float(worst[i]), "configuration": int(worst_k[i])}
                 for i, label in enumerate(frames)}  # fmt: skip
    named = b if a.key == REFERENCE else a
    failures = []
    for i, label in enumerate(frames):  # FRAMES order: the first failure is nearest the root
        if worst[i] <= tol:
            continue
        k, count = int(worst_k[i]), int(np.sum(errors[:, i] > tol))
        failures.append(Failure(
            file=_files(a, b), element=f"frame {frame_key(label)}",
            message=f"{a.label} vs {b.label}: {_frame_text(ctx, named, label)}: {quantity} "
            f"differs by {worst[i]:.3e} {unit} > {tol:g} {unit} in {count} of "
            f"{errors.shape[0]} configurations; the worst",
            configuration=k, q=tuple(map(float, ctx.q[k])),
        ))  # fmt: skip
    return CheckResult(
        name=f"poses {quantity}: {_short(a)} ~ {_short(b)}", group=GROUP,
        worst=float(np.max(worst, initial=0.0)), tolerance=tol, unit=unit,
        failures=tuple(failures), details={"frames": per_frame, "sources": [a.label, b.label]},
    )  # fmt: skip


def run(ctx: Context) -> list[CheckResult]:
    keys = [k for k in ctx.link_poses if k in ctx.sources]
    poses = {k: ctx.frame_poses(k)[0] for k in keys}
    results = []
    for ka, kb in combinations(keys, 2):
        frames = [f.id for f in FRAMES if f.id in poses[ka] and f.id in poses[kb]]
        position, rotation = pose_errors(poses[ka], poses[kb], frames)
        a, b = ctx.sources[ka], ctx.sources[kb]
        results.append(
            _pair_result(ctx, a, b, "position", position, frames, tolerances.POSE_POSITION, "m")
        )
        results.append(
            _pair_result(ctx, a, b, "rotation", rotation, frames, tolerances.POSE_ROTATION, "rad")
        )
    return results + wrist_rows(ctx)


def wrist_rows(ctx: Context) -> list[CheckResult]:
    """The wrist body's pose against the ring centre's, in each engine that poses it."""
    wrist = ctx.wrist
    if wrist is None:
        return []
    centre = np.eye(4)
    centre[:3, 3] = wrist.centre
    results = []
    for key in ("osim/opensim", "mjcf/mujoco"):
        poses = ctx.link_poses.get(key)
        if poses is None or key not in ctx.sources:
            continue
        source = ctx.sources[key]
        if wrist.name not in poses:
            results.append(CheckResult(
                f"poses: {key} wrist body on the ring", GROUP, float("inf"),
                tolerances.POSE_POSITION, "m", (Failure(source.file, f"body {wrist.name}",
                f"{source.label}: no body {wrist.name!r} (the auxiliary wrist body)"),)))
            continue
        body, ring = {"b": poses[wrist.name]}, {"b": poses[wrist.ring] @ centre}
        position, rotation = pose_errors(body, ring, ["b"])
        for quantity, errors, tol, unit in (("position", position, tolerances.POSE_POSITION,
                                             "m"),
                                            ("rotation", rotation, tolerances.POSE_ROTATION,
                                             "rad")):  # fmt: skip
            errors = np.where(np.isnan(errors[:, 0]), np.inf, errors[:, 0])
            k = int(np.argmax(errors))
            failures = () if errors[k] <= tol else (Failure(
                source.file, f"body {wrist.name}",
                f"{source.label}: the wrist body ({wrist.name}, its coordinates at the RPS "
                f"variables) is {errors[k]:.3e} {unit} from the ring centre's frame > {tol:g} "
                f"{unit}; the worst", configuration=k, q=tuple(map(float, ctx.q[k]))),)
            results.append(CheckResult(
                f"poses {quantity}: {key} wrist body on the ring centre", GROUP,
                float(errors[k]), tol, unit, failures))  # fmt: skip
    return results


__all__ = ["placing_joints", "pose_errors", "rotation_angle", "run", "wrist_rows"]
