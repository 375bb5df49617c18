"""The coupled model: the human's file and the exo's own .osim in one model, shared ground.

- The human part is the human model as OpenSim 4.6 prints it (``HumanArm.xml``: the current
  file format, the arm at the reference pose, the rest of the person locked there).
- The exo part is :func:`meii_model.writers.osim.to_element` of the fitted exo, unchanged but
  for three things: its mesh paths point into the exo's build (``exo/meshes/...``); the
  offset frame of its first joint carries frame 0's place in ground (Table 7: frame 0 is
  "aligned with the human torso": ground's axes at the human's shoulder joint centre); and a
  name that the human model already uses gets the prefix ``exo_``.
- Cuffs are BushingForces between an offset frame on each side, both placed at the cuff's
  point with the human segment's axes at the reference pose: the straps are put on at the
  reference pose, so they start undeflected.
- Human meshes: a mesh file found where OpenSim finds it for the human model (beside the
  file, or in its ``Geometry/`` folder) is referenced there by its absolute path (OpenSim
  4.6 resolves a relative path with folders from the working directory, not from the model's
  folder); with ``copy_meshes`` it is copied into the output's ``Geometry/`` instead,
  where OpenSim looks. One found nowhere is left out of the model (OpenSim would only warn,
  and draw nothing), and the report and the summary name it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.commands.coupling.exo import CUFF_BODIES
from meii_model.commands.coupling.human import HumanArm
from meii_model.commands.coupling.options import CUFFS, Cuff
from meii_model.robot.model import RobotModel
from meii_model.writers._format import fmt_vec
from meii_model.writers.osim import orientation, to_element

EXO_PREFIX = "exo_"
EXO_FOLDER = "exo"
GEOMETRY = "Geometry"
SETS = ("BodySet", "JointSet", "ConstraintSet", "ForceSet")


@dataclass(frozen=True)
class CuffPlacement:
    name: str
    exo_body: str
    human_body: str
    point: np.ndarray  # ground, at the reference pose
    in_exo: np.ndarray  # 4x4, the cuff frame in the exo body
    in_human: np.ndarray  # 4x4, in the human body
    cuff: Cuff


@dataclass(frozen=True)
class Coupled:
    root: etree._Element
    renamed: dict[str, str]
    meshes: HumanMeshes
    cuffs: tuple[CuffPlacement, ...]

    @property
    def copied_meshes(self) -> tuple[tuple[Path, str], ...]:
        return self.meshes.copied

    @property
    def dropped_meshes(self) -> tuple[str, ...]:
        return self.meshes.missing


@dataclass(frozen=True)
class HumanMeshes:
    """The human model's mesh files: referenced where found (name in the model, path written),
    copied (source, name in ``Geometry/``), or found nowhere (name in the model)."""

    referenced: tuple[tuple[str, str], ...]
    copied: tuple[tuple[Path, str], ...]
    missing: tuple[str, ...]

    def report(self) -> dict:
        return {"meshes_referenced": [written for _, written in self.referenced],
                "meshes_copied": [name for _, name in self.copied],
                "meshes_dropped": list(self.missing)}  # fmt: skip


def find_mesh(name: str, folders: tuple[Path, ...]) -> Path | None:
    """The first existing file ``folder / name`` (an absolute name as it is)."""
    if not name:
        return None
    if Path(name).is_absolute():
        return Path(name) if Path(name).is_file() else None
    return next((f / name for f in folders if (f / name).is_file()), None)


def place_meshes(
    names: list[str], folders: tuple[Path, ...], out_dir: Path, copy: bool,
    copy_folder: str = GEOMETRY, absolute: bool = False,
) -> tuple[dict[str, str | None], HumanMeshes]:  # fmt: skip
    """name -> the path to write into the coupled model (None: found nowhere), and the
    record. ``out_dir``: the output folder the paths are relative to (unless ``absolute``)."""
    written: dict[str, str | None] = {}
    referenced, copied, missing, taken = [], [], [], {}
    for name in names:
        if name in written:
            continue
        found = find_mesh(name, folders)
        if found is None:
            written[name] = None
            missing.append(name)
        elif copy:
            target = Path(name).name
            while taken.get(target, found) != found:  # two files of one name: keep both
                target = f"_{target}"
            taken[target] = found
            written[name] = f"{copy_folder}/{target}"
            copied.append((found, target))
        else:
            full = os.path.abspath(found)
            written[name] = Path(full if absolute else os.path.relpath(full, out_dir)).as_posix()
            referenced.append((name, written[name]))
    return written, HumanMeshes(tuple(referenced), tuple(copied), tuple(missing))


def cuff_placements(human: HumanArm, exo_poses: dict[str, np.ndarray], frame0: np.ndarray,
                    cuffs: dict[str, Cuff]) -> tuple[CuffPlacement, ...]:  # fmt: skip
    """Where each cuff sits: on the segment's line between its joint centres (upper arm:
    shoulder to elbow; forearm: elbow to wrist) at the cuff's ``position``; the handle at the
    grip point."""
    ends = {
        "upper_arm": (human.shoulder, human.elbow_centre),
        "forearm": (human.elbow_centre, human.wrist_centre),
    }
    segments = {"upper_arm": "upper_arm", "forearm": "forearm", "handle": "hand"}
    out = []
    for name in CUFFS:
        cuff = cuffs[name]
        if name == "handle":
            point = human.grip_point
            human_body = human.grip_body
            body_pose = _body_pose(human, human_body)
        else:
            start, end = ends[name]
            point = start + cuff.position * (end - start)
            human_body = human.bodies[segments[name]]
            body_pose = human.reference_poses[segments[name]]
        frame = np.eye(4)
        frame[:3, :3] = body_pose[:3, :3]
        frame[:3, 3] = point
        exo_pose = exo_poses[CUFF_BODIES[name]].copy()
        exo_pose[:3, 3] += frame0
        out.append(CuffPlacement(name, CUFF_BODIES[name], human_body, point.copy(),
                                 np.linalg.inv(exo_pose) @ frame,
                                 np.linalg.inv(body_pose) @ frame, cuff))  # fmt: skip
    return tuple(out)


def _body_pose(human: HumanArm, body: str) -> np.ndarray:
    for segment, name in human.bodies.items():
        if name == body:
            return human.reference_poses[segment]
    raise ValueError(f"grip body {body} is not one of the arm's segments")


def _sub(parent, tag, text=None, **attrib):
    element = etree.SubElement(parent, tag, **attrib)
    if text is not None:
        element.text = text
    return element


def _objects(model: etree._Element, tag: str) -> etree._Element:
    element = model.find(tag)
    if element is None:
        element = _sub(model, tag, name=tag.lower())
    objects = element.find("objects")
    if objects is None:
        objects = _sub(element, "objects")
    return objects


def _names(model: etree._Element) -> set[str]:
    out = set()
    for tag in SETS:
        for element in model.iterfind(f"{tag}/objects/*"):
            out.add(element.get("name"))
    out.update(c.get("name") for c in model.iter("Coordinate"))
    return out


def _rename_exo(exo_model: etree._Element, taken: set[str]) -> dict[str, str]:
    """Prefix the exo's names that the human model uses, and every reference to them."""
    renamed: dict[str, str] = {}
    own = _names(exo_model)
    for name in sorted(own):
        if name in taken:
            new = EXO_PREFIX + name
            while new in taken or new in own:
                new = EXO_PREFIX + new
            renamed[name] = new
    if not renamed:
        return renamed
    for element in exo_model.iter():
        if element.get("name") in renamed and element.tag not in ("PhysicalOffsetFrame",):
            element.set("name", renamed[element.get("name")])
        if element.tag.startswith("socket_") and element.text:
            parts = element.text.split("/")
            element.text = "/".join(renamed.get(p, p) if i == len(parts) - 1 and
                                    len(parts) > 1 else p for i, p in enumerate(parts))
        if element.tag in ("coordinate", "coordinates") and element.text and \
                element.getparent().tag != "CustomJoint":  # fmt: skip
            element.text = " ".join(renamed.get(w, w) for w in element.text.split())
    return renamed


def _human_meshes(model: etree._Element, source: Path, out_dir: Path, copy: bool) -> HumanMeshes:
    folder = Path(os.path.abspath(source)).parent
    meshes = list(model.iter("Mesh"))
    names = [((m.find("mesh_file").text or "").strip() if m.find("mesh_file") is not None
              else "") for m in meshes]  # fmt: skip
    # Absolute: OpenSim 4.6 looks a path with folders in it up from the working directory,
    # not from the model's (measured: tests/commands/coupling/test_couple.py).
    written, record = place_meshes(names, (folder, folder / GEOMETRY), out_dir, copy,
                                   absolute=True)  # fmt: skip
    for mesh, name in zip(meshes, names, strict=True):
        if written[name] is None:
            mesh.getparent().remove(mesh)
        else:
            mesh.find("mesh_file").text = written[name]
    return record


def _bushing(objects, cuff: CuffPlacement, exo_paths: dict[str, str], ground: str) -> None:
    element = _sub(objects, "BushingForce", name=f"{cuff.name}_cuff")
    components = _sub(element, "components")
    for frame_name, body_path, pose in (
        (f"{cuff.name}_cuff_on_exo", exo_paths[cuff.exo_body], cuff.in_exo),
        (f"{cuff.name}_cuff_on_human", f"/{cuff.human_body}" if cuff.human_body == ground
         else f"/bodyset/{cuff.human_body}", cuff.in_human),
    ):
        frame = _sub(components, "PhysicalOffsetFrame", name=frame_name)
        _sub(frame, "socket_parent", body_path)
        _sub(frame, "translation", fmt_vec(pose[:3, 3]))
        _sub(frame, "orientation", fmt_vec(orientation(pose[:3, :3])))
    _sub(element, "socket_frame1", f"{cuff.name}_cuff_on_exo")
    _sub(element, "socket_frame2", f"{cuff.name}_cuff_on_human")
    c = cuff.cuff
    _sub(element, "rotational_stiffness", fmt_vec([c.rotational_stiffness] * 3))
    _sub(element, "translational_stiffness", fmt_vec([c.translational_stiffness] * 3))
    _sub(element, "rotational_damping", fmt_vec([c.rotational_damping] * 3))
    _sub(element, "translational_damping", fmt_vec([c.translational_damping] * 3))


def coupled_element(human: HumanArm, exo: RobotModel, frame0: np.ndarray,
                    cuffs: tuple[CuffPlacement, ...], out_dir: Path,
                    copy_meshes: bool = False) -> Coupled:  # fmt: skip
    """The ``<OpenSimDocument>`` of the coupled model, to be written into ``out_dir``."""
    root = etree.fromstring(etree.tostring(human.xml.getroot()))
    model = root.find("Model")
    model.set("name", f"{human.model_name}_with_{exo.robot_name}")
    meshes = _human_meshes(model, human.path, Path(os.path.abspath(out_dir)), copy_meshes)
    exo_root = to_element(exo)
    exo_model = exo_root.find("Model")
    for mesh_file in exo_model.iter("mesh_file"):
        mesh_file.text = f"{EXO_FOLDER}/{mesh_file.text}"
    renamed = _rename_exo(exo_model, _names(model))
    first = exo_model.find("JointSet/objects")[0]
    offset = first.find("frames/PhysicalOffsetFrame/translation")
    offset.text = fmt_vec(np.array([float(v) for v in offset.text.split()]) + frame0)
    for tag in SETS:
        target = _objects(model, tag)
        for element in list(exo_model.iterfind(f"{tag}/objects/*")):
            target.append(element)
    exo_paths = {body: f"/bodyset/{renamed.get(body, body)}" for body in CUFF_BODIES.values()}
    forces = _objects(model, "ForceSet")
    for cuff in cuffs:
        _bushing(forces, cuff, exo_paths, human.ground)
    credits = model.find("credits")
    if credits is None:
        credits = _sub(model, "credits")
    credits.text = ((credits.text or "").strip() + " | Coupled with the MAHI Exo-II by "
                    f"meii-model {exo.version} ({exo.robot_name}).").lstrip(" |")  # fmt: skip
    return Coupled(root, renamed, meshes, cuffs)


__all__ = ["Coupled", "CuffPlacement", "HumanMeshes", "coupled_element", "cuff_placements",
           "find_mesh", "place_meshes"]  # fmt: skip
