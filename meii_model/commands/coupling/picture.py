"""The coupled person in ``meii-model render``: their meshes and arm segments with the exo.

A folder written by ``meii-model couple`` is drawn as its exo build (``exo/``) with the
person: the human model's own meshes placed by its engine at the reference pose (OpenSim for
``exo_human.osim``, MuJoCo at the ``neutral`` keyframe for ``exo_human.xml``), and over them
the arm's segments from ``coupling.json`` (shoulder, elbow, wrist, grip centres, in frame 0),
seen from the front and the arm's inner side. The person is drawn at the reference pose only,
so the exo must be too. Human meshes are drawn from both sides (their files' windings vary);
``.vtp`` files (OpenSim's) are read here (:func:`read_vtp`), others with trimesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.errors import InputError

ARM_COLOUR = "#c0504d"
#: The person's meshes (RGB, 0..1): bone.
HUMAN_COLOUR = (0.86, 0.80, 0.70)
#: MuJoCo geom groups drawn (its viewer's default: 0, 1, 2; collision and wrapping are above).
VISIBLE_GROUPS = (0, 1, 2)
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


def human_meshes(directory: str | Path) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """The person's meshes as triangles (N, 3, 3) in frame 0, with their colour."""
    directory = Path(directory)
    report = read_report(directory)
    try:
        engine = report.get("engine", "opensim")
        coupled = directory / report.get("coupled_model", "exo_human.osim")
        frame0 = np.array(report["frame0_in_ground_m"], float)
        world = report.get("frame0_in_world")
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{directory}/coupling.json: not a coupling report ({exc})") from None
    _check_coupled_model(coupled, engine)
    if engine == "mujoco":
        triangles = _mujoco_triangles(coupled, report.get("exo_prefix") or "exo/", world)
    else:
        triangles = _opensim_triangles(coupled, directory / "exo", frame0, report)
    return [(triangles, HUMAN_COLOUR)] if len(triangles) else []


def _check_coupled_model(path: Path, engine: str) -> None:
    """Before an engine opens the coupled model: a regular file of bounded size inside the
    folder, with no include, plugin or ``file=`` reference (only the person's meshes may be
    elsewhere: they are read as data)."""
    from meii_model.files.reading import read_inside
    from meii_model.validate.confine import check_mjcf, check_osim

    data = read_inside(path.parent, path.name, f"{path}", "model file")
    try:
        root = etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise InputError(f"{path}: not well-formed XML ({exc})") from None
    (check_mjcf if engine == "mujoco" else check_osim)(root, path.name, meshes_anywhere=True)


def _mujoco_triangles(path: Path, prefix: str, world: dict) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    from meii_model.commands.coupling.human_mjcf import compile_file
    from meii_model.errors import require

    mujoco = require("mujoco", "engines")
    model = compile_file(path, path.name)
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "neutral")
    mujoco.mj_resetDataKeyframe(model, data, max(key, 0))
    mujoco.mj_kinematics(model, data)
    w, x, y, z = world["quaternion_wxyz"]
    rotation = Rotation.from_quat([x, y, z, w]).as_matrix()
    origin = np.array(world["position_m"], float)
    out = []
    for g in range(model.ngeom):
        body = model.body(int(model.geom_bodyid[g])).name
        # The world's own geoms are the scene (a floor, a backdrop), not the person.
        if (int(model.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_MESH) or body.startswith(prefix)
                or int(model.geom_bodyid[g]) == 0
                or int(model.geom_group[g]) not in VISIBLE_GROUPS or model.geom_rgba[g][3] == 0):
            continue  # fmt: skip
        mesh = int(model.geom_dataid[g])
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = model.mesh_vert[start:start + count]
        first, faces = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        triangles = vertices[model.mesh_face[first:first + faces]]
        placed = triangles @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        out.append((placed - origin) @ rotation)
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def read_vtp(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3), triangles (M, 3)) of a VTK XML PolyData file with ASCII arrays:
    its points and its polygons, each fanned into triangles."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)
    root = etree.fromstring(data, parser)
    piece = root.find("PolyData/Piece")
    points = piece.find("Points/DataArray")
    polys = {a.get("Name"): a for a in piece.findall("Polys/DataArray")}
    if points is None or points.get("format") != "ascii" or not polys:
        raise ValueError("not an ASCII PolyData file")
    vertices = np.array(points.text.split(), float).reshape(-1, 3)
    connectivity = np.array(polys["connectivity"].text.split(), int)
    offsets = np.array(polys["offsets"].text.split(), int)
    triangles, start = [], 0
    for end in offsets:
        polygon = connectivity[start:end]
        triangles += [(polygon[0], polygon[k], polygon[k + 1]) for k in range(1, len(polygon) - 1)]
        start = end
    return vertices, np.array(triangles, int).reshape(-1, 3)


def _mesh(path: Path):
    """A person's mesh: read as a regular file within the mesh size limit (never a FIFO or
    a device, wherever the coupled model says it is), then parsed from its bytes."""
    import io

    from meii_model.files.reading import read_regular

    data = read_regular(path, f"mesh {path}", kind="mesh")
    if path.suffix.lower() == ".vtp":
        return read_vtp(data)
    import trimesh

    mesh = trimesh.load(io.BytesIO(data), file_type=path.suffix.lower().lstrip("."),
                        force="mesh")  # fmt: skip
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)


def _opensim_triangles(path: Path, exo_dir: Path, frame0: np.ndarray, report) -> np.ndarray:
    from meii_model.engines.opensim_engine import opensim_module
    from meii_model.writers.build_folder import BuildFolder

    osim = opensim_module()
    exo_bodies = {b.name for b in BuildFolder.open(exo_dir).model.bodies}
    exo_bodies |= {report.get("renamed", {}).get(b, b) for b in exo_bodies}
    from meii_model.commands.coupling.human import quiet

    with quiet():
        model = osim.Model(str(path))
        state = model.initSystem()
    folder = path.parent
    out = []
    bodies = model.getBodySet()
    for i in range(bodies.getSize()):
        body = bodies.get(i)
        if body.getName() in exo_bodies:
            continue
        for k in range(body.getPropertyByName("attached_geometry").size()):
            mesh = osim.Mesh.safeDownCast(body.get_attached_geometry(k))
            if mesh is None:
                continue
            name = mesh.get_mesh_file()
            found = next((c for c in (folder / name, folder / "Geometry" / name) if c.is_file()),
                         None)  # fmt: skip
            if found is None:
                continue
            try:
                vertices, faces = _mesh(found)
            except (ValueError, OSError, InputError, etree.XMLSyntaxError):
                continue
            scale = mesh.get_scale_factors().to_numpy()
            transform = mesh.getFrame().getTransformInGround(state)
            rot = np.array([[transform.R().get(r, c) for c in range(3)] for r in range(3)])
            placed = (vertices * scale)[faces] @ rot.T + transform.p().to_numpy()
            out.append(placed - frame0)
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


__all__ = ["AZIMUTH", "HUMAN_COLOUR", "arm_overlay", "azimuth", "exo_folder", "human_meshes",
           "read_vtp"]  # fmt: skip
