"""Everything the checks share: the manifest, the parsed files, the engines, the poses.

Each file is parsed once (the xacro template too: its declared arguments and its
expansion come from one :class:`~meii_model.engines.xacro_engine.Template`) and each engine
loaded once; a file or engine that fails is
recorded as a :class:`~meii_model.validate.report.Failure` naming the file (the checks that
need it then skip it), never an exception out of :func:`meii_model.validate.validate_build`.
An optional engine that is not installed is recorded in ``Context.missing`` (engine, files,
the ``pip install`` that installs it): the load check turns each into a failed row, because
a comparison that did not run is not an agreement.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from lxml import etree

from meii_model.engines._common import SAFE_PARSER
from meii_model.errors import MissingExtra
from meii_model.kinematics.serial import FRAMES, frame_poses
from meii_model.params import DEFAULT
from meii_model.robot.model import RobotModel, mirror_transform
from meii_model.validate.report import Failure
from meii_model.writers.manifest import frame_key

REFERENCE = "reference"
REFERENCE_LABEL = "reference kinematics (paper_transforms)"
OSIM_GROUND = "ground"
ENGINE_GROUND = "world"  # what every engine calls frame 0
#: A safe parser: no entities, no network (the engines' own).
PARSER = SAFE_PARSER


def reference_poses(q: np.ndarray, arm: str) -> dict[str, np.ndarray]:
    """Table 7 frame label -> (N, 4, 4) from the paper's transforms; mirrored for the left."""
    poses = frame_poses(q, DEFAULT.kin)
    return {label: mirror_transform(t) if arm == "left" else t for label, t in poses.items()}


@dataclass(frozen=True)
class PoseSource:
    """One engine reading one file: its frame poses are compared with every other's."""

    key: str  # "urdf/pinocchio"
    file: str  # the file's path in the build, e.g. "meii_exo.urdf"
    engine_name: str

    @property
    def label(self) -> str:
        if self.key == REFERENCE:
            return REFERENCE_LABEL
        return f"{self.file} [{self.engine_name}]"


@dataclass
class MissingEngine:
    """An optional engine that could not be imported, and the files it did not check."""

    engine: str  # "opensim", "pinocchio", "mujoco"
    message: str  # MissingExtra's message
    files: list[str] = field(default_factory=list)

    @property
    def install(self) -> str:
        """The command that installs it, e.g. ``pip install 'meii-model[opensim]'``."""
        found = re.search(r"pip install '[^']*'", self.message)
        return found.group(0) if found else self.message

    def as_dict(self) -> dict:
        return {"files": sorted(self.files), "install": self.install, "message": self.message}


@dataclass(eq=False)
class Context:
    """The build under validation. ``link_poses[key]``: link -> (N, 4, 4) per pose source."""

    build_dir: Path
    manifest: dict
    q: np.ndarray
    files: dict[str, str] = field(default_factory=dict)  # role -> relative path
    trees: dict[str, etree._Element] = field(default_factory=dict)  # role -> parsed root
    xacro_template: Any = None  # xacro_engine.Template: the xacro file, parsed once
    expanded_xacro: bytes | None = None
    engines: dict[str, Any] = field(default_factory=dict)  # pose-source key -> engine
    sources: dict[str, PoseSource] = field(default_factory=dict)
    link_poses: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    expected: RobotModel | None = None
    load_failures: list[Failure] = field(default_factory=list)
    missing: dict[str, MissingEngine] = field(default_factory=dict)  # engine -> what it lacks
    timings: dict[str, float] = field(default_factory=dict)
    #: Simulated seconds of the passive drop (``checks/drop.py``; 1 s unless asked otherwise).
    drop_duration: float = 1.0

    @property
    def arm(self) -> str:
        return str(self.manifest.get("arm"))

    @property
    def robot_name(self) -> str:
        return str(self.manifest.get("robot_name", f"meii_exo_{self.arm}"))

    def path(self, role: str) -> Path:
        return self.build_dir / self.files[role]

    def fail_load(self, file: str, message: str) -> None:
        self.load_failures.append(Failure(file=file, element="file", message=message))

    def timed(self, name: str, fn: Callable[[], Any]) -> Any:
        start = time.perf_counter()
        try:
            return fn()
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - start

    # ----------------------------------------------------------------------------------
    # Which engine link is which Table 7 frame.

    def frame_link(self, source: PoseSource, label: str) -> str:
        """The link (body) name that carries Table 7 frame ``label`` in ``source``."""
        entry = self.manifest["frames"][frame_key(label)]
        if source.key.startswith("osim/"):
            body = entry["osim_body"]
            return ENGINE_GROUND if body == OSIM_GROUND else body
        if source.key.startswith("mjcf/"):
            return entry.get("mjcf_body", entry["urdf_link"])
        return entry["urdf_link"]

    @property
    def up(self) -> str:
        """The build's up axis of the URDF and the MJCF ("y" unless built with ``--up z``)."""
        return str(self.manifest.get("up", "y"))

    @property
    def wrist(self):
        """The auxiliary wrist body the .osim and the MJCF carry (``physics.wrist_body``), or
        None: a build with ``--wrist-friction rails``, or a manifest from before format 1.1
        (which had no ``wrist_friction`` key and wrote the per-rail equivalent)."""
        if self.expected is None or self.manifest.get("wrist_friction", "rails") != "exact":
            return None
        from meii_model.robot.physics import wrist_body

        return wrist_body(self.expected)

    def frame_poses(self, key: str) -> tuple[dict[str, np.ndarray], list[str]]:
        """frame label -> (N, 4, 4) of one source, and the labels its file lacks."""
        poses = self.link_poses[key]
        if key == REFERENCE:
            return poses, []
        source = self.sources[key]
        out, missing = {}, []
        for frame in FRAMES:
            link = self.frame_link(source, frame.id)
            if link in poses:
                out[frame.id] = poses[link]
            else:
                missing.append(frame.id)
        return out, missing


def parse_xml(data: bytes | None = None, path: Path | None = None) -> etree._Element:
    if path is not None:
        return etree.parse(str(path), PARSER).getroot()
    return etree.fromstring(data, PARSER)


def first_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300] or type(exc).__name__


def guarded(ctx: Context, file: str, what: str, fn: Callable[[], Any]) -> Any:
    """Run ``fn``; a failure becomes a load failure naming ``file`` (None is returned).
    A missing optional engine ``what`` is recorded in ``ctx.missing`` with ``file`` (the load
    check fails a row for it)."""
    try:
        return fn()
    except MissingExtra as exc:
        entry = ctx.missing.setdefault(what, MissingEngine(what, first_line(exc)))
        if file not in entry.files:
            entry.files.append(file)
    except Exception as exc:  # noqa: BLE001 - any engine error is the file's verdict
        reason = _without_path(first_line(exc), ctx.build_dir / file)
        ctx.fail_load(file, f"{file}: {what} cannot load it: {reason}")
    return None


def _without_path(text: str, path: Path) -> str:
    """An engine's message without the file's path, which the failure already names."""
    for prefix in ("URDF ", "xacro ", ""):
        text = text.replace(f"{prefix}{path}: ", "")
    return text.replace("OpenSim cannot load it: ", "")


__all__ = [
    "Context", "ENGINE_GROUND", "MissingEngine", "PoseSource", "REFERENCE",
    "guarded", "parse_xml", "reference_poses",
]  # fmt: skip
