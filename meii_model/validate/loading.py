"""Parse every file of the build and load every engine once; compute every source's poses.

Pose sources, each one engine reading one file:

- ``reference``: :func:`meii_model.kinematics.serial.frame_poses` (M T M for a left build);
- ``urdf/yourdfpy``, ``urdf/pinocchio``, ``urdf/mujoco``: the URDF;
- ``xacro/yourdfpy``: the build's xacro copy expanded with the manifest's ``xacro_args``
  (the template parsed once, :attr:`Context.xacro_template`; yourdfpy reads the expansion);
- ``osim/opensim``: the ``.osim`` in OpenSim 4.6;
- ``mjcf/mujoco``: the MJCF in MuJoCo (its bodies and its closure sites).

A build made with ``--up z`` roots the URDF, the xacro and the MJCF in a +z-up frame: their
poses are taken relative to the link that carries frame 0 (the manifest's), so that every
source is compared in frame 0.

Meshes are not loaded (kinematics does not need them; their hashes are checked).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from meii_model.validate.context import (
    REFERENCE,
    Context,
    PoseSource,
    first_line,
    guarded,
    parse_xml,
    reference_poses,
)
from meii_model.validate.report import Failure
from meii_model.writers.manifest import frame_key


@dataclass(frozen=True)
class EngineSpec:
    key: str
    role: str  # the manifest's file role it reads
    engine: str  # module meii_model.engines.<engine>_engine


ENGINES: tuple[EngineSpec, ...] = (
    EngineSpec("urdf/yourdfpy", "urdf", "yourdfpy"),
    EngineSpec("urdf/pinocchio", "urdf", "pinocchio"),
    EngineSpec("urdf/mujoco", "urdf", "mujoco"),
    EngineSpec("xacro/yourdfpy", "xacro", "yourdfpy"),
    EngineSpec("osim/opensim", "osim", "opensim"),
    EngineSpec("mjcf/mujoco", "mjcf", "mjcf"),
)
XML_ROLES = ("urdf", "srdf", "osim", "mjcf")


def _engine_module(name: str):
    return importlib.import_module(f"meii_model.engines.{name}_engine")


def parse_files(ctx: Context) -> None:
    """Parse the URDF, SRDF and .osim as XML; parse the xacro copy once and expand it with
    the manifest's ``xacro_args``."""
    for role in XML_ROLES:
        if role in ctx.files:
            path = ctx.path(role)
            tree = guarded(ctx, ctx.files[role], "lxml", lambda p=path: parse_xml(path=p))
            if tree is not None:
                ctx.trees[role] = tree
    if "xacro" in ctx.files:
        xacro, file = _engine_module("xacro"), ctx.files["xacro"]
        template = guarded(ctx, file, "xacro", lambda: xacro.read_template(ctx.path("xacro")))
        if template is None:
            return
        ctx.xacro_template = template
        args = ctx.manifest.get("xacro_args", {})
        from meii_model.engines.xacro_sandbox import expand_untrusted

        data = guarded(ctx, file, "xacro",
                       lambda: expand_untrusted(template, args, ctx.build_dir))  # fmt: skip
        if data is not None:
            ctx.expanded_xacro = data
            tree = guarded(ctx, file, "lxml (expanded)", lambda: parse_xml(data))
            if tree is not None:
                ctx.trees["xacro"] = tree


def open_engine(ctx: Context, spec: EngineSpec):
    """The engine of ``spec`` on this build's file, meshes ignored (raises what the engine
    raises). The xacro copy's engine reads the expansion :func:`parse_files` made."""
    module = _engine_module(spec.engine)
    if spec.role == "xacro":
        return module.from_bytes(ctx.expanded_xacro, ctx.path("xacro").parent, meshes=False,
                                 source=f"xacro {ctx.files['xacro']}")  # fmt: skip
    return module.load(ctx.path(spec.role), meshes=False)


def engines_for(ctx: Context) -> list[EngineSpec]:
    """The engines that apply to the files this build has."""
    return [spec for spec in ENGINES if spec.role in ctx.files]


def load_engine(ctx: Context, spec: EngineSpec) -> None:
    """Load one engine; a failure is recorded against its file."""
    if spec.role == "xacro" and ctx.expanded_xacro is None:
        return  # the expansion failed: already a failure
    if spec.role != "xacro" and not ctx.path(spec.role).is_file():
        ctx.fail_load(ctx.files[spec.role], f"{ctx.files[spec.role]}: missing from the build")
        return
    engine = guarded(ctx, ctx.files[spec.role], spec.engine, lambda: open_engine(ctx, spec))
    if engine is not None:
        ctx.engines[spec.key] = engine
        ctx.sources[spec.key] = PoseSource(spec.key, ctx.files[spec.role], spec.engine)


def in_frame0(ctx: Context, source: PoseSource, poses: dict) -> dict:
    """Poses relative to the link that carries frame 0: the root, unless ``--up z``."""
    frame0 = ctx.frame_link(source, "0")
    if ctx.up != "z" or source.key.startswith("osim/") or frame0 not in poses:
        return poses
    inverse = np.linalg.inv(poses[frame0])
    return {link: inverse @ pose for link, pose in poses.items()}


def compute_poses(ctx: Context, key: str) -> None:
    """Every link's pose at every configuration, once per source."""
    if key == REFERENCE:
        ctx.sources[REFERENCE] = PoseSource(REFERENCE, "", "numpy")
        ctx.link_poses[REFERENCE] = reference_poses(ctx.q, ctx.arm)
        return
    engine = ctx.engines.get(key)
    if engine is None:
        return
    source = ctx.sources[key]
    try:
        ctx.link_poses[key] = in_frame0(ctx, source, engine.link_poses(ctx.q))
    except Exception as exc:  # noqa: BLE001 - an engine that cannot pose the file fails it
        ctx.fail_load(source.file, f"{source.label}: cannot compute poses: {first_line(exc)}")
        del ctx.sources[key]
        return
    for label in ctx.frame_poses(key)[1]:
        link = ctx.frame_link(source, label)
        ctx.load_failures.append(Failure(
            file=source.file, element=f"frame {frame_key(label)} ({link})",
            message=f"{source.label}: no link or body {link!r} for Table 7 frame {label}",
        ))  # fmt: skip


__all__ = [
    "ENGINES", "EngineSpec", "compute_poses", "engines_for", "load_engine", "open_engine",
    "parse_files",
]  # fmt: skip
