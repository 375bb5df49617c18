"""The coupled arm in ``meii-model render``: its segments as lines over the exo's meshes.

A folder written by ``meii-model couple`` is drawn as its exo build (``exo/``) with the arm's
segments from ``coupling.json`` (shoulder, elbow, wrist, grip centres at the reference pose,
in frame 0), seen from the front and the arm's inner side. The arm is drawn at the reference
pose only, so the exo must be too.
"""

from __future__ import annotations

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


REPORT = "coupling.json"


def read_report(directory: str | Path) -> dict:
    """The coupled folder's ``coupling.json``: read from inside the folder (not through a
    link, a regular file within the report's size limit), JSON bounded in depth and digits."""
    from meii_model.files.reading import read_inside
    from meii_model.writers.manifest_check import loads_bounded

    where = f"{Path(directory) / REPORT}"
    raw = read_inside(directory, REPORT, where, "coupling report")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where}: not a coupling report (not UTF-8: {exc.reason})") from None
    report = loads_bounded(text, where)
    if not isinstance(report, dict):
        raise InputError(f"{where}: not a coupling report (not a JSON object)")
    return report


def azimuth(directory: str | Path) -> float:
    """The camera heading for the coupled folder's arm."""
    try:
        return AZIMUTH[read_report(directory)["human"]["side"]]
    except (KeyError, TypeError) as exc:
        raise InputError(f"{directory}/{REPORT}: not a coupling report ({exc!r})") from None


def exo_folder(directory: str | Path) -> Path:
    """The coupled folder's exo build, ``exo/``: a plain folder inside it (a symbolic link to
    another build is refused, never followed)."""
    import os
    import stat

    exo = Path(directory) / "exo"
    try:
        mode = os.lstat(exo).st_mode
    except OSError:
        raise InputError(f"{exo}: missing; a coupled folder holds its exo build") from None
    if stat.S_ISLNK(mode):
        raise InputError(f"{exo}: is a symbolic link; a coupled folder is read only from "
                         "inside it, never through a link")  # fmt: skip
    if not stat.S_ISDIR(mode):
        raise InputError(f"{exo}: not a folder; a coupled folder holds its exo build")
    return exo


def arm_overlay(directory: str | Path, pose: dict) -> list[tuple[np.ndarray, str, float]]:
    """The arm's polylines for :func:`meii_model.commands.render.render_pose`."""
    if pose:
        raise InputError(f"--pose: a coupled folder ({directory}) is drawn at its reference "
                         "pose; give no --pose")  # fmt: skip
    path = Path(directory) / REPORT
    report = read_report(directory)
    try:
        human = report["human"]
        frame0 = np.array(report["frame0_in_ground_m"], float)
        points = {k: np.array(human[k], float) - frame0
                  for k in ("shoulder_m", "elbow_centre_m", "wrist_centre_m", "grip_m")}
        if any(p.shape != (3,) or not np.all(np.isfinite(p)) for p in points.values()):
            raise ValueError("a point is not three finite numbers (m)")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a coupling report ({exc})") from None
    arm = np.stack([points["shoulder_m"], points["elbow_centre_m"], points["wrist_centre_m"]])
    hand = np.stack([points["wrist_centre_m"], points["grip_m"]])
    return [(arm, ARM_COLOUR, ARM_WIDTH), (hand, ARM_COLOUR, HAND_WIDTH)]
