"""Link meshes made from the paper's dimensions (Table 5, Section 4), one per body.

The paper gives dimensions, not CAD. Each mesh here is a few primitives (boxes, cylinders,
spheres, ring sectors) placed in its body's own frame, which *is* the body's Table 7 frame
(``kinematics.serial.paper_transforms``), so that the parts meet where the paper's frames say:
the upper arm reaches the elbow at ``(a2, -a3, 0)``, the forearm reaches the forearm ring at
``(a4, 0, 0)`` and the counterweight bar at ``(-a41, 0, a42)``, the forearm ring has radius R
and carries the slider pivots ``R_X(alpha5_i) [0, R, a5]``, each rail's tip is its spherical
bearing ``B_i`` and the wrist ring (radius r) holds the bearings at ``13b_i``.

Sizes the paper does not give (cross-sections, thicknesses) are :class:`DesignSizes`; a few
lengths come from Section 4's mass properties (docs/meshes.md). Each mesh is the union of
closed, outward-wound shells that overlap (no boolean operation: that would need another
library and its version would decide the bytes), so it is watertight with a positive volume,
but its volume is not the body's: the inertia always comes from Section 4, never from a mesh.

The left arm's meshes are the right's reflected by M = diag(1, 1, -1) in the body frame (the
left body frames are M T M of the right's, so a vertex v becomes M v), winding corrected.
Every mesh is binary STL with a zero header and fixed tessellation counts: the same inputs
give the same bytes.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from meii_model.errors import InputError
from meii_model.kinematics.rotations import homogeneous, rot_x
from meii_model.kinematics.serial import ring_attachment_points
from meii_model.params import KinematicParams, MassProperties, Params
from meii_model.robot.model import ARMS, MIRROR_TRANSFORM, build_model, check_arm
from meii_model.robot.subject import FIELD_RANGES

#: Polygon sides of a full circle (rings, cylinders); a sector gets its share, at least 2.
CIRCLE_SEGMENTS = 48
#: Subdivisions of the icosphere used for the bearing housings (320 faces).
SPHERE_SUBDIVISIONS = 2
#: A user mesh larger than this many times the generated one is taken for a unit error.
USER_MESH_SCALE_LIMIT = 20.0
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class DesignSizes:
    """Sizes the paper does not give (m): this project's choice, docs/meshes.md."""

    post_section: float = 0.04  # support post (linear bearing), square
    post_cap_half: float = 0.035  # end caps of the post
    post_cap_height: float = 0.02
    block_half_height: float = 0.045  # base block (slide carriage) along y
    block_half_depth: float = 0.035  # base block in z, and behind the post in x
    bar_half: float = 0.018  # upper arm bars, half the section
    abduction_disc_radius: float = 0.03
    elbow_housing_radius: float = 0.04
    elbow_housing_half_width: float = 0.022
    elbow_motor_radius: float = 0.028
    elbow_motor_half_length: float = 0.06
    elbow_shaft_radius: float = 0.025
    elbow_shaft_half_length: float = 0.035
    forearm_beam_half: float = 0.012  # forearm beam, half the section in z
    counterweight_bar_radius: float = 0.008
    ring_width: float = 0.016  # forearm ring, along x
    ring_thickness: float = 0.014  # forearm ring, radial
    flange_inner_offset: float = 0.032  # rotor flange: radii R - 0.032 .. R - 0.018
    flange_outer_offset: float = 0.018
    race_inner_offset: float = 0.046  # forearm's pronation race: R - 0.046 .. R - 0.033
    race_outer_offset: float = 0.033
    race_half_angle: float = math.radians(70.0)  # the race spans the bottom +-70 deg
    slider_half: float = 0.016  # slider block, half its size in x and y
    slider_top: float = 0.004  # slider block beyond the pivot, along +z
    slider_below_rail: float = 0.010  # slider block beyond the rail line, along -z
    slider_pin_radius: float = 0.005
    slider_pin_length: float = 0.012
    slot_clearance: float = 0.002  # between a slider and the ends of its ring slot
    rail_half_y: float = 0.004  # rail section 8 mm x 10 mm
    rail_half_z: float = 0.005
    rail_stop_half: float = 0.007  # the end stop at the rail's back end
    rail_stop_length: float = 0.01
    bearing_radius: float = 0.009  # spherical bearing housings
    wrist_ring_width: float = 0.012
    wrist_ring_thickness: float = 0.010
    handle_bar_height: float = 0.03  # the handle's slide bar under frame 14, along y
    handle_bar_half_z: float = 0.008
    handle_carriage_half_x: float = 0.016
    handle_carriage_half_z: float = 0.012
    handle_carriage_below: float = 0.020
    handle_carriage_above: float = 0.004


SIZES = DesignSizes()


# --------------------------------------------------------------------------------------
# Primitives: closed shells with outward normals, fixed tessellation.


def box(lower, upper) -> trimesh.Trimesh:
    """Axis-aligned box between two corners."""
    return trimesh.creation.box(bounds=np.array([lower, upper], dtype=float))


def cylinder(start, end, radius: float) -> trimesh.Trimesh:
    """Solid cylinder of ``radius`` between two points."""
    segment = np.array([start, end], dtype=float)
    return trimesh.creation.cylinder(radius=radius, segment=segment, sections=CIRCLE_SEGMENTS)


def sphere(centre, radius: float) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=radius)
    mesh.apply_translation(np.asarray(centre, dtype=float))
    return mesh


def ring_sector(
    inner: float, outer: float, x0: float, x1: float, start: float = 0.0, stop: float = 2 * math.pi
) -> trimesh.Trimesh:
    """A ring about the x axis with a rectangular section (radii ``inner``..``outer``, x from
    ``x0`` to ``x1``), swept over the angles ``start``..``stop``; a full turn closes on itself.

    Angles are measured from +y toward +z, as in ``R_X(angle) e_y`` (the paper's ``5r_i`` and
    ``13b_i``).
    """
    sweep = stop - start
    full = math.isclose(sweep, 2 * math.pi)
    n = CIRCLE_SEGMENTS if full else max(2, math.ceil(CIRCLE_SEGMENTS * sweep / (2 * math.pi)))
    stations = n if full else n + 1
    angles = start + sweep * np.arange(stations) / n
    # The section's corners A, B, C, D, counterclockwise in the (x, radius) plane, so that a
    # quad swept along +angle faces outward (e_x x e_radius = e_angle).
    section = np.array([[x0, inner], [x1, inner], [x1, outer], [x0, outer]])
    cos, sin = np.cos(angles), np.sin(angles)
    vertices = np.empty((stations, 4, 3))
    vertices[:, :, 0] = section[:, 0]
    vertices[:, :, 1] = section[:, 1] * cos[:, None]
    vertices[:, :, 2] = section[:, 1] * sin[:, None]
    index = np.arange(stations * 4).reshape(stations, 4)
    faces = []
    for k in range(n):
        here, there = index[k], index[(k + 1) % stations]
        for p in range(4):
            q = (p + 1) % 4
            faces += [[here[p], here[q], there[q]], [here[p], there[q], there[p]]]
    if not full:
        a, b, c, d = index[0]
        faces += [[a, c, b], [a, d, c]]  # the start cap faces -e_angle
        a, b, c, d = index[-1]
        faces += [[a, b, c], [a, c, d]]
    return trimesh.Trimesh(vertices.reshape(-1, 3), np.array(faces), process=False)


def _rotated_x(mesh: trimesh.Trimesh, angle: float) -> trimesh.Trimesh:
    mesh.apply_transform(homogeneous(rot_x(angle)))
    return mesh


def _union(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """The parts as one mesh of overlapping closed shells.

    A vertex that two shells share (at STL's float32 precision) would merge when the file is
    read and leave edges with four faces: the parts must not touch at a corner."""
    owners: dict[bytes, int] = {}
    for index, part in enumerate(parts):
        for key in {v.tobytes() for v in part.vertices.astype(np.float32)}:
            if owners.setdefault(key, index) != index:
                raise AssertionError(f"mesh parts {owners[key]} and {index} share a vertex")
    return trimesh.util.concatenate(parts)


# --------------------------------------------------------------------------------------
# One builder per body; each returns the body's parts in its own (Table 7) frame.


@dataclass(frozen=True)
class _Context:
    kin: KinematicParams
    mass: dict[str, MassProperties]
    s: DesignSizes


def _base(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 1: the support post (the linear bearing along y) with its end caps.

    The post spans the slide travel q4 allowed by the subject settings plus the block."""
    s = c.s
    q4_lo, q4_hi = FIELD_RANGES["slide_height"]
    bottom = min(q4_lo, 0.0) - s.block_half_height - 0.01
    top = max(q4_hi, 0.0) + s.block_half_height + 0.01
    h, f, t = s.post_section / 2, s.post_cap_half, s.post_cap_height
    return [
        box([-h, bottom, -h], [h, top, h]),
        box([-f, bottom - t, -f], [f, bottom + 0.001, f]),
        box([-f, top - 0.001, -f], [f, top + t, f]),
    ]


def _base_block(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 2: the carriage on the post, reaching frame 3's face at x = a1 (2_3T)."""
    s = c.s
    d, hy = s.block_half_depth, s.block_half_height
    return [box([-d, -hy, -d], [c.kin.a1, hy, d])]


def _upper_arm(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 3: the abduction disc at the origin, an L-bracket down and forward to the elbow at
    (a2, -a3, 0) (3_4T), the elbow housing there and the elbow motor (near the Section 4 COM)."""
    s, kin = c.s, c.kin
    b = s.bar_half
    elbow = np.array([kin.a2, -kin.a3, 0.0])
    motor_x = c.mass["3"].com[0]
    hw = s.elbow_housing_half_width
    return [
        cylinder([-0.002, 0, 0], [0.015, 0, 0], s.abduction_disc_radius),
        box([0.004, -kin.a3 - b + 0.001, -b + 0.001], [0.004 + 2 * b, 0.03, b - 0.001]),
        box([0.005, -kin.a3 - b, -b], [kin.a2, -kin.a3 + b, b]),
        cylinder(elbow + [0, 0, -hw], elbow + [0, 0, hw], s.elbow_housing_radius),
        cylinder(
            [motor_x, -kin.a3, -s.elbow_motor_half_length],
            [motor_x, -kin.a3, s.elbow_motor_half_length],
            s.elbow_motor_radius,
        ),
    ]


def _forearm(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 4: the elbow shaft, a beam under the forearm to the pronation race just behind
    the forearm ring at x = a4 (4_5T), and the counterweight bar: a strut along z to a42 and the
    bar along -x over the counterweight's travel from -a41 (4_4'T)."""
    s, kin = c.s, c.kin
    hz = s.forearm_beam_half
    race_inner = kin.R - s.race_inner_offset
    race_outer = kin.R - s.race_outer_offset
    beam_top, beam_bottom = -race_inner + 0.002, -race_outer - 0.001
    race_x0, race_x1 = kin.a4 - 0.032, kin.a4 - 0.010
    q7_max = FIELD_RANGES["counterweight"][1]
    cw_half = _counterweight_size(c.mass["4'"])[1]
    sh = s.elbow_shaft_half_length
    r = s.counterweight_bar_radius
    return [
        cylinder([0, 0, -sh], [0, 0, sh], s.elbow_shaft_radius),
        box([-0.014, beam_bottom + 0.001, -hz + 0.002], [0.014, 0.0, hz - 0.002]),
        box([-0.015, beam_bottom, -hz], [race_x1 - 0.002, beam_top, hz]),
        ring_sector(
            race_inner, race_outer, race_x0, race_x1,
            math.pi - s.race_half_angle, math.pi + s.race_half_angle,
        ),
        box([-0.010, -0.010, sh - 0.005], [0.010, 0.010, kin.a42 + r + 0.002]),
        cylinder([0.009, 0, kin.a42], [-kin.a41 - q7_max - cw_half, 0, kin.a42], r),
    ]  # fmt: skip


def _counterweight_size(props: MassProperties) -> tuple[float, float]:
    """(radius, half thickness) of the solid disc about z with Section 4's mass and inertia
    about its COM: Izz = m a^2 / 2, Ixx = m (3 a^2 + h^2) / 12."""
    m = props.mass
    ixx, izz = props.com_inertia[0, 0], props.com_inertia[2, 2]
    radius = math.sqrt(2 * izz / m)
    thickness = math.sqrt(max(12 * ixx / m - 3 * radius**2, 0.0))
    return radius, thickness / 2


def _counterweight(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 4': a solid disc about z centred on the origin (its COM), sized from Section 4."""
    radius, half = _counterweight_size(c.mass["4'"])
    return [cylinder([0, 0, -half], [0, 0, half], radius)]


def _slider_box(s: DesignSizes, kin: KinematicParams) -> tuple[np.ndarray, np.ndarray]:
    """Corners of a slider block in its frame: around the rail line (z = -a6, 6_9T) up to the
    pivot on its z axis (5_6T)."""
    h = s.slider_half
    return np.array([-h, -h, -kin.a6 - s.slider_below_rail]), np.array([h, h, s.slider_top])


def _slot_angles(c: _Context) -> list[tuple[float, float]]:
    """Angular window of each slider's slot in the forearm ring (angles from +y toward +z).

    Slider i sits on the ring's radial line at alpha5_i, its block spanning the tangential
    offsets a5 + z for z over the block (its pivot is a5 off that line, 5_6T)."""
    s, kin = c.s, c.kin
    lower, upper = _slider_box(s, kin)
    t_lo = kin.a5 + lower[2] - s.slot_clearance
    t_hi = kin.a5 + upper[2] + s.slot_clearance
    # A point of the ring at angle a + phi and radius rho is rho sin(phi) off the radial line;
    # the innermost radius needs the widest slot.
    inner = kin.R - s.ring_thickness / 2
    return [(a + math.asin(t_lo / inner), a + math.asin(t_hi / inner)) for a in kin.alpha5_i]


def _wrist_base(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 5: the forearm ring of radius R about x in the y-z plane (Fig. 4), slotted where
    the three sliders pivot; behind it a rotor flange on three spokes, which turns in the
    forearm's race (q8)."""
    s, kin = c.s, c.kin
    hw, ht = s.ring_width / 2, s.ring_thickness / 2
    slots = sorted(_slot_angles(c))
    parts = []
    for (_, end), (start, _) in zip(
        slots, slots[1:] + [(slots[0][0] + 2 * math.pi, 0)], strict=True
    ):
        parts.append(ring_sector(kin.R - ht, kin.R + ht, -hw, hw, end, start))
    flange_in, flange_out = kin.R - s.flange_inner_offset, kin.R - s.flange_outer_offset
    parts.append(ring_sector(flange_in, flange_out, -0.030, -0.012))
    alphas = sorted(kin.alpha5_i)
    for a, b in zip(alphas, alphas[1:] + [alphas[0] + 2 * math.pi], strict=True):
        spoke = box([-0.030, flange_in + 0.004, -0.005], [-0.004, kin.R - ht + 0.003, 0.005])
        parts.append(_rotated_x(spoke, (a + b) / 2))
    return parts


def _slider(c: _Context) -> list[trimesh.Trimesh]:
    """Frames 6-8: a block the rail slides through (at z = -a6) and its pivot pin on the z axis
    of the frame, which enters the forearm ring's slot end."""
    s = c.s
    lower, upper = _slider_box(s, c.kin)
    pin_end = upper[2] + s.slider_pin_length
    return [
        box(lower, upper),
        cylinder([0, 0, upper[2] - 0.002], [0, 0, pin_end], s.slider_pin_radius),
    ]


def rail_length(mass: MassProperties) -> float:
    """The rail's length (m): twice the distance of its Section 4 COM behind the tip."""
    return 2 * abs(mass.com[0])


def _rail(c: _Context) -> list[trimesh.Trimesh]:
    """Frames 9-11: a bar from the tip at the spherical bearing B_i (the origin) back along -x,
    long enough for the rail travel, with an end stop."""
    s = c.s
    length = rail_length(c.mass["9"])
    hy, hz, hs = s.rail_half_y, s.rail_half_z, s.rail_stop_half
    return [
        box([-length + s.rail_stop_length / 2, -hy, -hz], [0.0, hy, hz]),
        box([-length, -hs, -hs], [-length + s.rail_stop_length, hs, hs]),
    ]


def _bearing_housing(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 12: the housing of spherical bearing 1, centred on B_1 (the origin)."""
    return [sphere([0, 0, 0], c.s.bearing_radius)]


def _wrist_ring(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 13: the wrist ring of radius r in its y-z plane, housings at the bearings B_2, B_3
    (13b_i; B_1's housing is frame 12), and the slide bar of the handle under frame 14's
    origin (a10 + q18, -a9, 0) over the handle's travel q18 (13_14T)."""
    s, kin = c.s, c.kin
    hw, ht = s.wrist_ring_width / 2, s.wrist_ring_thickness / 2
    points = ring_attachment_points(kin)
    q18_hi = FIELD_RANGES["handle_position"][1]
    bar_end = kin.a10 + q18_hi + s.handle_carriage_half_x + 0.004
    hz = s.handle_bar_half_z
    return [
        ring_sector(kin.r - ht, kin.r + ht, -hw, hw),
        sphere(points[1], s.bearing_radius),
        sphere(points[2], s.bearing_radius),
        box([-hw + 0.002, -kin.a9 - s.handle_bar_height, -hz], [bar_end, -kin.a9, hz]),
    ]


def grip_size(mass: MassProperties) -> tuple[float, float]:
    """(length, radius) of the grip, from Section 4: the grip runs from the origin along +y to
    twice the COM's y; its radius is that of a solid cylinder with the given Iyy = m a^2 / 2
    about its COM (the axis through the COM along y)."""
    return 2 * mass.com[1], math.sqrt(2 * mass.com_inertia[1, 1] / mass.mass)


def _handle(c: _Context) -> list[trimesh.Trimesh]:
    """Frame 14: the carriage on the slide bar and the grip along +y (COM at y = 0.068)."""
    s = c.s
    length, radius = grip_size(c.mass["14"])
    hx, hz = s.handle_carriage_half_x, s.handle_carriage_half_z
    return [
        box([-hx, -s.handle_carriage_below, -hz], [hx, s.handle_carriage_above, hz]),
        cylinder([0, 0.002, 0], [0, length, 0], radius),
    ]


BUILDERS: dict[str, Callable[[_Context], list[trimesh.Trimesh]]] = {
    "base": _base,
    "base_block": _base_block,
    "upper_arm": _upper_arm,
    "forearm": _forearm,
    "counterweight": _counterweight,
    "wrist_base": _wrist_base,
    "slider1": _slider,
    "slider2": _slider,
    "slider3": _slider,
    "rail1": _rail,
    "rail2": _rail,
    "rail3": _rail,
    "bearing_housing1": _bearing_housing,
    "wrist_ring": _wrist_ring,
    "handle": _handle,
}


# --------------------------------------------------------------------------------------
# The public API.


def body_mesh(body_name: str, params: Params, sizes: DesignSizes = SIZES) -> trimesh.Trimesh:
    """The right arm's visual mesh of one body, in its Table 7 frame."""
    if body_name not in BUILDERS:
        raise InputError(f"body {body_name!r}: no mesh; bodies with meshes: {', '.join(BUILDERS)}")
    return _union(BUILDERS[body_name](_Context(params.kin, params.mass, sizes)))


def collision_hull(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The collision mesh: the convex hull of the visual mesh (qhull, deterministic)."""
    return trimesh.convex.convex_hull(mesh)


def mirrored(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """M v for every vertex, M = diag(1, 1, -1); trimesh reverses the winding (det M < 0) so
    the normals stay outward."""
    out = mesh.copy()
    out.apply_transform(MIRROR_TRANSFORM)
    return out


def generate_meshes(model) -> dict[str, trimesh.Trimesh]:
    """File name -> mesh for every body of ``model`` with a mesh: visual and collision.

    The right arm's meshes are built from ``model.params``; the left arm's are their mirror
    images (the left model's body frames are M T M of the right's)."""
    meshes: dict[str, trimesh.Trimesh] = {}
    for body in model.bodies:
        if body.mesh is None:
            continue
        visual = body_mesh(body.name, model.params)
        collision = collision_hull(visual)
        if model.arm == "left":
            visual, collision = mirrored(visual), mirrored(collision)
        meshes[body.mesh] = visual
        if body.collision_mesh is not None:
            meshes[body.collision_mesh] = collision
    return meshes


def stl_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Binary STL (80-byte zero header), deterministic."""
    return trimesh.exchange.stl.export_stl(mesh)


def committed_mesh_dir(arm: str) -> Path:
    """The repository's committed meshes of one arm: ``meshes/<arm>/``."""
    check_arm(arm, "arm")
    return REPO_ROOT / "meshes" / arm


def stale_meshes(model, directory: Path) -> list[str]:
    """File names in ``directory`` that differ from a fresh generation for ``model``: missing,
    changed, or extra ``.stl`` files (empty: the folder is up to date). Sorted."""
    directory = Path(directory)
    expected = {name: stl_bytes(mesh) for name, mesh in generate_meshes(model).items()}
    present = {p.name for p in directory.glob("*.stl")} if directory.is_dir() else set()
    stale = [name for name in expected if name not in present]
    stale += [n for n in present & expected.keys() if (directory / n).read_bytes() != expected[n]]
    stale += list(present - expected.keys())
    return sorted(stale)


def write_meshes(model, out_dir: Path, mesh_dir: Path | None = None) -> list[Path]:
    """Write every body's visual and collision mesh into ``out_dir``; return the paths written.

    Without ``mesh_dir`` the generated meshes are written. With it, the user's own meshes
    (CAD, in metres, in each body's Table 7 frame of this arm) replace the generated ones of
    the bodies they are given for, by file name: ``<link>.stl`` replaces that body's visual
    mesh, ``<link>_collision.stl`` its collision mesh (when only the visual is given, the
    collision mesh is the convex hull of the user's visual mesh). Every other body keeps its
    generated meshes. A folder holding no body's mesh is refused (a wrong folder, not a
    choice to replace nothing).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if mesh_dir is None:
        return _write_generated(generate_meshes(model), out_dir)
    return _copy_user_meshes(model, Path(mesh_dir), out_dir)


def _write_generated(meshes: dict[str, trimesh.Trimesh], out_dir: Path) -> list[Path]:
    written = []
    for name, mesh in meshes.items():
        path = out_dir / name
        path.write_bytes(stl_bytes(mesh))
        written.append(path)
    return written


def _copy_user_meshes(model, mesh_dir: Path, out_dir: Path) -> list[Path]:
    if not mesh_dir.is_dir():
        raise InputError(f"--mesh-dir {str(mesh_dir)!r}: not a directory")
    names = [n for body in model.bodies for n in (body.mesh, body.collision_mesh) if n]
    given = {n for n in names if (mesh_dir / n).is_file()}
    if not given:
        raise InputError(f"--mesh-dir {str(mesh_dir)!r}: holds none of the bodies' meshes "
                         f"(<link>.stl or <link>_collision.stl: {', '.join(names[:4])}, ...)")
    written = []
    generated: dict[str, trimesh.Trimesh] = {}
    for body in model.bodies:
        if body.mesh is None:
            continue
        user = None
        if body.mesh in given:
            user = _load_user_mesh(mesh_dir / body.mesh, body.name, model.params)
            written.append(_copy(mesh_dir / body.mesh, out_dir / body.mesh))
        if body.collision_mesh is not None and body.collision_mesh in given:
            _load_user_mesh(mesh_dir / body.collision_mesh, body.name, model.params)
            written.append(_copy(mesh_dir / body.collision_mesh, out_dir / body.collision_mesh))
        elif body.collision_mesh is not None and user is not None:
            path = out_dir / body.collision_mesh
            path.write_bytes(stl_bytes(collision_hull(user)))
            written.append(path)
        missing = [n for n in (body.mesh, body.collision_mesh)
                   if n is not None and out_dir / n not in written]  # fmt: skip
        if missing:
            generated = generated or generate_meshes(model)
            written += _write_generated({n: generated[n] for n in missing}, out_dir)
    return written


def _copy(source: Path, target: Path) -> Path:
    if source.resolve() != target.resolve():
        shutil.copyfile(source, target)
    return target


def _load_user_mesh(path: Path, body: str, params: Params) -> trimesh.Trimesh:
    """Load a user's STL, refusing what cannot be one body's mesh in metres."""

    mesh = load_stl(path, f"--mesh-dir: body {body!r}:")
    size = float(np.max(mesh.extents))
    expected = float(np.max(body_mesh(body, params).extents))
    if size > USER_MESH_SCALE_LIMIT * expected:
        raise InputError(
            f"mesh {str(path)!r} of body {body!r}: {size:.4g} m across, over "
            f"{USER_MESH_SCALE_LIMIT:g} times the expected {expected:.3g} m; meshes are in "
            "metres (is it in millimetres?)"
        )
    return mesh


def load_stl(path: Path, what: str, data: bytes | None = None):
    """The triangle mesh of the STL file ``path`` (InputError when it is not a usable one):
    its bytes ``data``, or read from ``path`` (a regular file within the mesh size limit)."""
    import io

    from meii_model.files.reading import read_regular

    path = Path(path)
    if data is None:
        data = read_regular(path, f"{what} {path}", "mesh")
    try:
        if not data:
            raise InputError(f"{what} {path}: empty file, not an STL mesh")
        mesh = trimesh.load_mesh(io.BytesIO(data), file_type="stl")
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds for a bad file
        raise InputError(f"{what} {path}: not a readable STL ({type(exc).__name__})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{what} {path}: no triangles; not a usable mesh")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{what} {path}: vertices that are NaN or infinite")
    return mesh


def check_arm_meshes(model, mesh_dir: Path, read=None) -> None:
    """Refuse a mesh of ``mesh_dir`` that is the other arm's generated mesh. ``read(name)``
    gives a mesh file's bytes (None when it is absent); default: read from ``mesh_dir``."""
    from meii_model.files.reading import read_regular

    mesh_dir = Path(mesh_dir)
    if read is None:
        def read(name: str) -> bytes | None:
            path = mesh_dir / name
            return read_regular(path, f"mesh {path}", "mesh") if path.is_file() else None

    own = None
    for body in model.bodies:
        if body.mesh is None:
            continue
        data = read(body.mesh)
        if data is None:
            continue
        if own is None:
            own = {k: stl_bytes(m) for k, m in generate_meshes(model).items()}
            other_arm = next(a for a in ARMS if a != model.arm)
            other = {k: stl_bytes(m) for k, m in generate_meshes(build_model(other_arm)).items()}
        if data != own.get(body.mesh) and data == other.get(body.mesh):
            raise InputError(f"mesh {mesh_dir / body.mesh}: is the {other_arm} arm's mesh; "
                             f"this is the {model.arm} arm (--arm)")  # fmt: skip


__all__ = [
    "CIRCLE_SEGMENTS", "SIZES", "DesignSizes", "body_mesh", "check_arm_meshes", "collision_hull",
    "committed_mesh_dir", "generate_meshes", "grip_size", "load_stl", "mirrored", "rail_length",
    "stale_meshes", "stl_bytes", "write_meshes",
]  # fmt: skip
