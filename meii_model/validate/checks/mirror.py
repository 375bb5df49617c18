"""A left build is the mirror image of the right arm: every frame is M T_right M.

M = diag(1, 1, -1, 1) reflects through the sagittal plane z = 0 of frame 0
(docs/conventions.md). For the same coordinates q, every file's Table 7 frame must equal the
mirrored right-arm reference ``M frame_poses(q) M`` (the paper's right-arm transforms
mirrored by :func:`meii_model.robot.model.mirror_transform`), and every rotation must stay proper
(det R = +1: a file that reflected instead of mirroring would hold left-handed frames, which
no URDF or OpenSim joint can represent). The manifest's mirror plane must be z = 0.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.serial import FRAMES
from meii_model.robot.model import MIRROR_PLANE_NORMAL
from meii_model.validate import tolerances
from meii_model.validate.checks.poses import pose_errors
from meii_model.validate.context import REFERENCE, Context, reference_poses
from meii_model.validate.report import CheckResult, Failure
from meii_model.writers.manifest import frame_key

GROUP = "mirror"
PLANE_NORMAL = list(MIRROR_PLANE_NORMAL)


def _worst(errors: np.ndarray):
    errors = np.where(np.isnan(errors), np.inf, errors)
    k, f = np.unravel_index(np.argmax(errors), errors.shape)
    return float(errors[k, f]), int(k), int(f)


def run(ctx: Context) -> list[CheckResult]:
    if ctx.arm != "left":
        return []
    mirrored = reference_poses(ctx.q, "left")  # M T_right M of the paper's transforms
    failures, worst, details = [], 0.0, {}
    normal = [float(v) for v in ctx.manifest.get("mirror_plane_normal", [])]
    if normal != PLANE_NORMAL:
        failures.append(Failure("manifest.json", "mirror_plane_normal",
                                f"manifest.json: mirror_plane_normal = {normal}; the left arm "
                                f"mirrors through z = 0, normal {PLANE_NORMAL}"))  # fmt: skip
    for key, source in ctx.sources.items():
        if key == REFERENCE or key not in ctx.link_poses:
            continue
        poses = ctx.frame_poses(key)[0]
        frames = [f.id for f in FRAMES if f.id in poses]
        position, rotation = pose_errors(poses, mirrored, frames)
        stacked = np.stack([poses[f][..., :3, :3] for f in frames], axis=1)
        handedness = np.abs(np.linalg.det(stacked) - 1.0)
        rows = (("position", position, tolerances.POSE_POSITION, "m"),
                ("rotation", rotation, tolerances.POSE_ROTATION, "rad"),
                ("det R - 1", handedness, tolerances.DETERMINANT, ""))  # fmt: skip
        details[key] = {}
        for quantity, errors, tol, unit in rows:
            value, k, f = _worst(errors)
            details[key][quantity] = {"worst": value, "configuration": k,
                                      "frame": frame_key(frames[f])}
            if quantity != "det R - 1":
                worst = max(worst, value)
            if value > tol:
                failures.append(Failure(
                    source.file, f"frame {frame_key(frames[f])}",
                    f"{source.label}: frame {frames[f]} is not the mirror image M T_right M of "
                    f"the right arm: {quantity} off by {value:.3e} {unit} > {tol:g}",
                    configuration=k, q=tuple(map(float, ctx.q[k])),
                ))  # fmt: skip
    return [CheckResult("mirror: left files = M T_right M", GROUP, worst,
                        tolerances.POSE_POSITION, "m|rad", tuple(failures), details)]  # fmt: skip


__all__ = ["run"]
