"""A picture of the model at a pose: its meshes drawn headless with matplotlib (Agg).

:func:`render_pose` sets the elbow and forearm, solves the wrist (``solve_rps`` with alpha,
beta, xc, then ``serial_from_rps`` for q9..q17), keeps the passive coordinates at the model's
defaults, places every body's mesh with ``model.link_poses(q)`` and draws them as one
depth-sorted set of flat-shaded triangles in an orthographic view.

The camera looks along a direction in the world x-y plane (from the front, above the arm), so
the mirror plane's normal z is horizontal in the image and the light has no z component: the
left arm's picture is the right's flipped left to right (tests/commands/test_render.py).
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import trimesh
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from meii_model.errors import InputError, SolverError
from meii_model.files.output import atomic_write
from meii_model.kinematics.rps import solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.robot.meshes import check_arm_meshes, generate_meshes, load_stl

#: Pose keys: elbow and forearm (q6, q8) and the wrist (alpha, beta) in degrees, xc in metres.
POSE_KEYS = ("elbow", "forearm", "alpha", "beta", "xc")
DEFAULT_SIZE = (800, 600)
SIZE_LIMITS = (32, 8000)  # pixels, each side
DPI = 100
#: Camera: elevation above the world x-z plane and azimuth (0: from the front, +x), degrees.
CAMERA_ELEVATION = 25.0
CAMERA_AZIMUTH = 0.0
#: World (x forward, y up, z lateral) -> plot axes (x, -z, y): a rotation, so the picture is
#: not itself mirrored, with the world's up as matplotlib's vertical axis.
WORLD_TO_PLOT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: Light from the front, above (world frame, no z component: mirror-symmetric shading).
LIGHT = np.array([0.55, 0.835, 0.0]) / np.linalg.norm([0.55, 0.835, 0.0])
AMBIENT = 0.38
BACKGROUND = "white"
#: The picture's format by the output's suffix (PNG by Agg, the others by Pillow); standard
#: output (``-``) gets PNG.
PICTURE_FORMATS = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".tif": "tiff",
                   ".tiff": "tiff", ".webp": "webp"}  # fmt: skip
MAX_EDGE = 0.03  # m: longer faces are split for the depth sort
EDGE_ON = 1e-6  # cosine below which a face is taken as seen edge-on (or from behind)
FILL = 0.94  # fraction of the image's width or height the scene spans
FRAME_AXIS_LENGTH = 0.035  # m
FRAME_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z

#: Colour of each body's mesh (RGB, 0..1).
BODY_COLOURS: dict[str, tuple[float, float, float]] = {
    "base": (0.36, 0.38, 0.42),
    "base_block": (0.50, 0.52, 0.56),
    "upper_arm": (0.20, 0.42, 0.70),
    "forearm": (0.22, 0.50, 0.78),
    "counterweight": (0.30, 0.30, 0.32),
    "wrist_base": (0.90, 0.55, 0.15),
    "slider1": (0.55, 0.60, 0.66),
    "slider2": (0.55, 0.60, 0.66),
    "slider3": (0.55, 0.60, 0.66),
    "rail1": (0.78, 0.80, 0.83),
    "rail2": (0.78, 0.80, 0.83),
    "rail3": (0.78, 0.80, 0.83),
    "bearing_housing1": (0.85, 0.20, 0.20),
    "wrist_ring": (0.93, 0.66, 0.20),
    "handle": (0.15, 0.15, 0.17),
}
OTHER_COLOUR = (0.6, 0.6, 0.6)


def pose_coordinates(model, pose: Mapping[str, float], option: str = "--pose") -> np.ndarray:
    """q (18,) of ``pose`` (keys of :data:`POSE_KEYS`; missing keys: the model's neutral pose).

    Raises InputError for an unknown key or an elbow/forearm angle outside its range, and
    SolverError (from ``solve_rps``) when the wrist cannot reach (alpha, beta, xc); each
    message starts with ``option``, the name the user gave the pose by."""
    unknown = [key for key in pose if key not in POSE_KEYS]
    if unknown:
        raise InputError(f"{option} key {unknown[0]!r}: allowed keys are {', '.join(POSE_KEYS)}")
    for key, value in pose.items():
        if not math.isfinite(float(value)):
            raise InputError(f"{option} {key}={value}: not a finite number")
    q = model.default_q.copy()
    for key, name in (("elbow", "elbow_flexion"), ("forearm", "forearm_pronation")):
        if key in pose:
            q[COORDINATE_INDEX[name]] = _checked_angle(model, key, name, float(pose[key]), option)
    subject = model.subject
    alpha = math.radians(pose["alpha"]) if "alpha" in pose else subject.wrist_flexion
    beta = math.radians(pose["beta"]) if "beta" in pose else subject.wrist_deviation
    xc = float(pose["xc"]) if "xc" in pose else model.neutral_xc
    try:
        solution = solve_rps(np.array([alpha, beta, xc]), params=model.params)
    except SolverError as exc:
        raise SolverError(f"{option}: {exc}") from None
    q[8:17] = serial_from_rps(solution.q, model.params)[0]
    return q


def _checked_angle(model, key: str, coordinate: str, degrees: float, option: str) -> float:
    spec = model.coordinate(coordinate)
    value = math.radians(degrees)
    if not spec.lower - 1e-12 <= value <= spec.upper + 1e-12:
        raise InputError(
            f"{option} {key}={degrees:g}: outside {math.degrees(spec.lower):g} .. "
            f"{math.degrees(spec.upper):g} deg"
        )
    return value


def picture_format(out, option: str = "-o") -> str:
    """The format written to ``out``, by its suffix (:data:`PICTURE_FORMATS`; ``-``: PNG)."""
    if str(out) == "-":
        return "png"
    suffix = Path(out).suffix.lower()
    if suffix not in PICTURE_FORMATS:
        raise InputError(f"{option} {out}: the picture's format goes by its suffix; allowed: "
                         f"{', '.join(PICTURE_FORMATS)}")  # fmt: skip
    return PICTURE_FORMATS[suffix]


def _check_size(size, option: str = "--size") -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"{option} {size!r}: expected two whole numbers of pixels") from None
    lo, hi = SIZE_LIMITS
    if not (lo <= width <= hi and lo <= height <= hi):
        raise InputError(f"{option} {width}x{height}: each side must be {lo} .. {hi} pixels")
    return width, height


def mesh_reader(folder: Path, mesh_dir: Path):
    """``name -> bytes`` (None when absent) of the meshes in ``mesh_dir``, read from inside
    the input ``folder`` (:func:`meii_model.files.reading.open_inside`: never through a
    symbolic link, a regular file within the mesh size limit)."""
    from meii_model.files.reading import read_inside

    relative = Path(mesh_dir).relative_to(folder).as_posix()

    def read(name: str) -> bytes | None:
        where = f"mesh {Path(mesh_dir) / name}"
        try:
            return read_inside(folder, f"{relative}/{name}", where, "mesh")
        except InputError as exc:
            if str(exc).endswith("no such file"):
                return None
            raise

    return read


def load_meshes(model, mesh_dir: Path | None, folder: Path | None = None
                ) -> dict[str, trimesh.Trimesh]:  # fmt: skip
    """Body name -> visual mesh: from ``mesh_dir`` by the body's file name (read from inside
    the input ``folder`` when given: :func:`mesh_reader`), else generated."""
    if mesh_dir is None:
        generated = generate_meshes(model)
        return {b.name: generated[b.mesh] for b in model.bodies if b.mesh is not None}
    read = mesh_reader(Path(folder) if folder is not None else Path(mesh_dir).parent, mesh_dir)
    meshes = {}
    for body in model.bodies:
        if body.mesh is None:
            continue
        data = read(body.mesh)
        if data is None:
            raise InputError(f"mesh folder {mesh_dir}: body {body.name!r} needs {body.mesh!r}")
        meshes[body.name] = load_stl(Path(mesh_dir) / body.mesh, "mesh", data)
    return meshes


def _shaded(colour, normals: np.ndarray) -> np.ndarray:
    """Flat shading: ambient plus Lambert under :data:`LIGHT`, per face (N, 4) RGBA."""
    light = AMBIENT + (1.0 - AMBIENT) * np.clip(normals @ LIGHT, 0.0, 1.0)
    rgb = np.clip(np.asarray(colour)[None, :] * light[:, None], 0.0, 1.0)
    return np.column_stack([rgb, np.ones(len(rgb))])


def _scene(model, q: np.ndarray, meshes: dict[str, trimesh.Trimesh],
           azimuth: float = CAMERA_AZIMUTH, extra=()):  # fmt: skip
    """World triangles (N, 3, 3) facing the camera, their face colours (N, 4), link poses.

    Faces turned away from the camera are dropped (every mesh is closed and outward) and long
    faces are split, so that sorting the triangles by depth draws them in the right order."""
    poses = model.link_poses(q[None])
    toward_camera = WORLD_TO_PLOT.T @ _screen_axes(azimuth)[2]
    triangles, colours = [], []
    for name, mesh in meshes.items():
        t = poses[name][0]
        vertices, faces = trimesh.remesh.subdivide_to_size(
            mesh.vertices, mesh.faces, max_edge=MAX_EDGE, max_iter=8
        )
        world = vertices[faces] @ t[:3, :3].T + t[:3, 3]
        normals = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        visible = normals @ toward_camera > EDGE_ON  # edge-on faces draw as stray lines
        triangles.append(world[visible])
        colours.append(_shaded(BODY_COLOURS.get(name, OTHER_COLOUR), normals[visible]))
    for world, colour in extra:  # drawn from both sides: their windings are not known
        normals = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        normals *= np.where(normals @ toward_camera < 0, -1.0, 1.0)[:, None]
        triangles.append(world)
        colours.append(_shaded(colour, normals))
    return np.concatenate(triangles), np.concatenate(colours), poses


def render_pose(
    model,
    pose: Mapping[str, float],
    out: Path,
    size: tuple[int, int] = DEFAULT_SIZE,
    show_frames: bool = False,
    mesh_dir: Path | None = None,
    inputs: tuple = (),
    overlay: list[tuple[np.ndarray, str, float]] | None = None,
    azimuth: float = CAMERA_AZIMUTH,
    extra: list[tuple[np.ndarray, tuple[float, float, float]]] | None = None,
    folder: Path | None = None,
) -> Path:
    """Draw ``model`` at ``pose`` into the picture ``out`` of ``size`` = (width, height) px,
    in the format of its suffix (:func:`picture_format`).

    ``pose``: any of elbow, forearm, alpha, beta (deg) and xc (m); missing keys take the
    model's neutral pose. ``show_frames`` adds the Table 7 frames as small RGB axes (x, y, z)
    with their labels. ``mesh_dir``: a folder of ``<link>.stl`` files (a build's ``meshes/``);
    None draws freshly generated meshes. ``overlay``: polylines drawn over the meshes, each
    (points (N, 3) in frame 0, colour, line width), e.g. a coupled arm's segments.
    ``azimuth``: the camera's heading about the vertical (deg; 0 from the front). ``extra``:
    more meshes, each (triangles (N, 3, 3) in frame 0, colour), e.g. a coupled person's.
    ``folder``: the input folder the meshes are read from (never through a link; nothing is
    written inside it)."""
    width, height = _check_size(size)
    kind = picture_format(out)
    q = pose_coordinates(model, pose)
    triangles, colours, poses = _scene(model, q, load_meshes(model, mesh_dir, folder), azimuth,
                                       extra or ())  # fmt: skip
    plot_triangles = triangles @ WORLD_TO_PLOT.T

    figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor=BACKGROUND)
    FigureCanvasAgg(figure)
    axes = figure.add_axes(_square_axes_rect(width, height), projection="3d")
    axes.set_proj_type("ortho")
    axes.view_init(elev=CAMERA_ELEVATION, azim=azimuth, roll=0.0)
    axes.set_axis_off()
    axes.set_facecolor(BACKGROUND)
    axes.computed_zorder = False  # frames drawn over the meshes, meshes sorted among themselves
    collection = Poly3DCollection(
        plot_triangles, facecolors=colours, edgecolors=colours, linewidths=0.6
    )
    axes.add_collection3d(collection)
    lines = [(np.asarray(points) @ WORLD_TO_PLOT.T, c, w) for points, c, w in overlay or []]
    _fit(axes, np.concatenate([plot_triangles.reshape(-1, 3), *(p for p, _, _ in lines)]),
         width, height, azimuth)  # fmt: skip
    for points, colour, line_width in lines:
        axes.plot(*points.T, color=colour, linewidth=line_width, solid_capstyle="round",
                  marker="o", markersize=line_width * 0.9, zorder=9)  # fmt: skip
    if show_frames:
        _draw_frames(axes, model, poses)
    # No "Software" entry: the same picture gives the same bytes whatever matplotlib made it
    # (Pillow's formats carry none).
    picture = io.BytesIO()
    figure.savefig(picture, format=kind, dpi=DPI, facecolor=BACKGROUND,
                   metadata={"Software": None} if kind == "png" else None)  # fmt: skip
    folders = [] if folder is None else [folder]
    return atomic_write(out, picture.getvalue(), "-o", inputs=inputs, folders=folders)


def _screen_axes(azimuth: float = CAMERA_AZIMUTH) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The camera's right, up and towards-viewer directions in plot coordinates."""
    el, az = math.radians(CAMERA_ELEVATION), math.radians(azimuth)
    right = np.array([-math.sin(az), math.cos(az), 0.0])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return right, up, np.cross(right, up)


def _fit(axes, points: np.ndarray, width: int, height: int,
         azimuth: float = CAMERA_AZIMUTH) -> None:  # fmt: skip
    """Centre the scene's picture in the image and zoom it to span :data:`FILL` of it.

    Equal scale on all axes, limits a cube about the scene. matplotlib settles the 3D axes'
    box only when drawing, and places the limits' centre a few pixels off the axes' centre,
    so one draw measures the scene in pixels; the zoom and a shift of the limits along the
    camera's right and up directions then centre it exactly (so the left arm's picture is the
    right's mirrored pixel for pixel)."""
    right, up, toward = _screen_axes(azimuth)
    screen = points @ np.column_stack([right, up, toward])
    middle = (screen.min(axis=0) + screen.max(axis=0)) / 2
    centre = middle[0] * right + middle[1] * up + middle[2] * toward
    half = 0.5 * float(np.max(points.max(axis=0) - points.min(axis=0)))
    _set_limits(axes, centre, half)
    axes.set_box_aspect((1.0, 1.0, 1.0), zoom=1.0)
    axes.figure.canvas.draw()
    extent = np.ptp(_pixels(axes, points), axis=0)
    axes.set_box_aspect((1.0, 1.0, 1.0), zoom=FILL * min(width / extent[0], height / extent[1]))
    pixels = _pixels(axes, points)
    offset = np.array([width, height]) / 2 - (pixels.min(axis=0) + pixels.max(axis=0)) / 2
    for k, direction in enumerate((right, up)):
        lo, hi = np.argmin(screen[:, k]), np.argmax(screen[:, k])
        pixels_per_metre = (pixels[hi, k] - pixels[lo, k]) / (screen[hi, k] - screen[lo, k])
        centre = centre - offset[k] / pixels_per_metre * direction
    _set_limits(axes, centre, half)


def _set_limits(axes, centre: np.ndarray, half: float) -> None:
    for setter, c in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), centre, strict=True):
        setter(c - half, c + half)


def _pixels(axes, points: np.ndarray) -> np.ndarray:
    """Figure pixel coordinates (N, 2) of plot points, through matplotlib's projection."""
    xs, ys, _ = proj3d.proj_transform(*points.T, axes.get_proj())
    return axes.transData.transform(np.column_stack([xs, ys]))


def _square_axes_rect(width: int, height: int) -> tuple[float, float, float, float]:
    """A square axes of the image's larger side, centred (it overflows the shorter side):
    matplotlib keeps a 3D axes square, and this lets the scene use the whole image."""
    side = max(width, height)
    return ((1 - side / width) / 2, (1 - side / height) / 2, side / width, side / height)


def _draw_frames(axes, model, poses) -> None:
    for frame, body in model.frame_bodies.items():
        if frame == "0":
            continue
        t = poses[body][0]
        origin = WORLD_TO_PLOT @ t[:3, 3]
        for axis, colour in enumerate(FRAME_COLOURS):
            tip = WORLD_TO_PLOT @ (t[:3, 3] + FRAME_AXIS_LENGTH * t[:3, axis])
            segment = np.stack([origin, tip])
            axes.plot(*segment.T, color=colour, linewidth=1.2, zorder=10)
        axes.text(*origin, f" {frame}", fontsize=7, color="black", zorder=11)


def model_for_folder(directory: Path, arm: str | None = None):
    """The model and mesh folder of a build folder: (RobotModel, meshes folder or None).

    A build folder (:class:`~meii_model.writers.build_folder.BuildFolder`) gives its model (its arm
    and subject settings) and its meshes; ``arm``, when given, must agree. A folder without a
    manifest (e.g. made by ``meii-model meshes``) gives the default model of ``arm``, which
    must then be given, with the folder's ``meshes/``."""
    from meii_model.robot.model import build_model
    from meii_model.writers.build_folder import BuildFolder, check_listed_meshes
    from meii_model.writers.manifest import MANIFEST_NAME, MESH_ROLE_PREFIX

    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"DIR {str(directory)!r}: not found or not a folder")
    if not os.path.lexists(directory / MANIFEST_NAME):  # a link or a FIFO there is refused
        if arm is None:  # a mistyped build folder must not draw the default model silently
            raise InputError(
                f"DIR {str(directory)!r}: no {MANIFEST_NAME}; give a build folder (meii-model "
                "build), or --arm to draw that arm's default model with DIR's meshes/"
            )
        mesh_dir = directory / "meshes"
        model = build_model(arm)
        if mesh_dir.is_symlink():
            raise InputError(f"{mesh_dir}: is a symbolic link; an input folder is read only "
                             "from inside it, never through a link")  # fmt: skip
        if mesh_dir.is_dir():
            check_arm_meshes(model, mesh_dir, mesh_reader(directory, mesh_dir))
        return model, (mesh_dir if mesh_dir.is_dir() else None)
    folder = BuildFolder.open(directory)
    if arm is not None and arm != folder.arm:
        raise InputError(f"--arm {arm}: the build in {directory} is the {folder.arm} arm")
    check_listed_meshes(directory, folder.manifest, MESH_ROLE_PREFIX)
    return folder.model, folder.mesh_dir


__all__ = [
    "POSE_KEYS", "load_meshes", "model_for_folder", "pose_coordinates",
    "render_pose",
]  # fmt: skip
