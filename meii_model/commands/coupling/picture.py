"""The coupled arm in ``meii-model render``: its segments as lines over the exo's meshes.

A folder written by ``meii-model couple`` is drawn as its exo build (``exo/``) with the arm's
segments from ``coupling.json`` (shoulder, elbow, wrist, grip centres at the reference pose,
in frame 0), seen from the front and the arm's inner side. The arm is drawn at the reference
pose only, so the exo must be too.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from meii_model.errors import InputError

ARM_COLOUR = "#c0504d"
ARM_WIDTH = 9.0
HAND_WIDTH = 6.0
#: The camera's heading for a coupled folder (deg): from the front and the arm's inner side,
#: where the forearm runs across the picture instead of toward the camera; mirrored for the
#: left arm, so that its picture is the right's mirror image.
AZIMUTH = {"right": -45.0, "left": 45.0}


def azimuth(directory: str | Path) -> float:
    """The camera heading for the coupled folder's arm."""
    try:
        side = json.loads((Path(directory) / "coupling.json").read_text(encoding="utf-8"))[
            "human"]["side"]  # fmt: skip
        return AZIMUTH[side]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{directory}/coupling.json: not a coupling report ({exc})") from None


def exo_folder(directory: str | Path) -> Path:
    return Path(directory) / "exo"


def arm_overlay(directory: str | Path, pose: dict) -> list[tuple[np.ndarray, str, float]]:
    """The arm's polylines for :func:`meii_model.commands.render.render_pose`."""
    if pose:
        raise InputError(f"--pose: a coupled folder ({directory}) is drawn at its reference "
                         "pose; give no --pose")  # fmt: skip
    path = Path(directory) / "coupling.json"
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
        human = report["human"]
        frame0 = np.array(report["frame0_in_ground_m"], float)
        points = {k: np.array(human[k], float) - frame0
                  for k in ("shoulder_m", "elbow_centre_m", "wrist_centre_m", "grip_m")}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a coupling report ({exc})") from None
    arm = np.stack([points["shoulder_m"], points["elbow_centre_m"], points["wrist_centre_m"]])
    hand = np.stack([points["wrist_centre_m"], points["grip_m"]])
    return [(arm, ARM_COLOUR, ARM_WIDTH), (hand, ARM_COLOUR, HAND_WIDTH)]
