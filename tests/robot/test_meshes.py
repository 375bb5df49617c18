"""The link meshes: closed and outward, reproducible, committed, sized by the paper, mirrored.

Meshes are checked as they are written (binary STL read back), since that is what every
engine loads.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from meii_model.errors import InputError
from meii_model.params import ACTUATED, DEFAULT, MASS_PROPERTIES
from meii_model.robot.meshes import (
    SIZES,
    collision_hull,
    committed_mesh_dir,
    generate_meshes,
    grip_size,
    rail_length,
    stale_meshes,
    stl_bytes,
    write_meshes,
)
from meii_model.robot.model import ARMS, MIRROR, build_model
from meii_model.robot.subject import FIELD_RANGES

KIN = DEFAULT.kin
#: Tolerance (m) of a mesh dimension against the paper's value: 1 mm.
DIMENSION_TOL = 1e-3
#: STL stores float32: a coordinate is exact to about 1e-8 m.
FLOAT32_TOL = 1e-7


@pytest.fixture(scope="module")
def models():
    return {arm: build_model(arm) for arm in ARMS}


@pytest.fixture(scope="module")
def generated(models):
    return {arm: generate_meshes(models[arm]) for arm in ARMS}


@pytest.fixture(scope="module")
def written(generated):
    """File name -> mesh read back from its STL bytes, per arm."""
    return {
        arm: {name: _read(stl_bytes(mesh)) for name, mesh in meshes.items()}
        for arm, meshes in generated.items()
    }


def _read(data: bytes) -> trimesh.Trimesh:
    return trimesh.load_mesh(io.BytesIO(data), file_type="stl")


def _radial(vertices: np.ndarray) -> np.ndarray:
    """Distance from the x axis (the axis of both rings)."""
    return np.hypot(vertices[:, 1], vertices[:, 2])


# --------------------------------------------------------------------------------------
# Every mesh: closed, consistently wound, outward.


@pytest.mark.parametrize("arm", ARMS)
def test_every_body_with_a_mesh_has_both_files(models, generated, arm):
    expected = set()
    for body in models[arm].bodies:
        if body.frame not in (None, "0"):
            assert body.mesh == f"{body.name}.stl"
            assert body.collision_mesh == f"{body.name}_collision.stl"
            expected |= {body.mesh, body.collision_mesh}
    assert set(generated[arm]) == expected


@pytest.mark.parametrize("arm", ARMS)
def test_every_mesh_is_watertight_and_outward(written, arm):
    for name, mesh in written[arm].items():
        assert mesh.is_watertight, name
        assert mesh.is_winding_consistent, name
        assert mesh.volume > 0, name
        # Each closed shell encloses positive volume: no shell is inside out.
        for shell in mesh.split(only_watertight=False):
            assert shell.is_watertight, name
            assert shell.volume > 0, name


@pytest.mark.parametrize("arm", ARMS)
def test_collision_meshes_are_convex_hulls_of_the_visual(written, arm):
    for name, mesh in written[arm].items():
        if not name.endswith("_collision.stl"):
            continue
        visual = written[arm][name.replace("_collision", "")]
        assert mesh.is_convex, name
        assert len(mesh.faces) <= len(visual.faces) + 4, name  # simplified, not refined
        # The hull encloses the visual mesh: every visual vertex is on its inner side.
        normals, origins = mesh.face_normals, mesh.triangles[:, 0]
        distances = np.einsum("fk,vfk->vf", normals, visual.vertices[:, None, :] - origins)
        assert distances.max() < FLOAT32_TOL, name


# --------------------------------------------------------------------------------------
# Reproducible and committed.


def test_generation_is_byte_reproducible():
    for arm in ARMS:
        first = {n: stl_bytes(m) for n, m in generate_meshes(build_model(arm)).items()}
        second = {n: stl_bytes(m) for n, m in generate_meshes(build_model(arm)).items()}
        assert first == second


def test_stl_is_binary_with_a_zero_header(generated):
    data = stl_bytes(generated["right"]["rail1.stl"])
    assert data[:80] == bytes(80)
    faces = int.from_bytes(data[80:84], "little")
    assert len(data) == 84 + 50 * faces


@pytest.mark.parametrize("arm", ARMS)
def test_committed_meshes_equal_a_fresh_generation(models, arm):
    folder = committed_mesh_dir(arm)
    assert folder.is_dir(), f"{folder} missing: run meii-model meshes"
    assert stale_meshes(models[arm], folder) == [], "run meii-model meshes and commit meshes/"


def test_stale_meshes_detects_a_changed_missing_or_extra_file(models, tmp_path):
    model = models["right"]
    write_meshes(model, tmp_path)
    assert stale_meshes(model, tmp_path) == []
    data = bytearray((tmp_path / "rail2.stl").read_bytes())
    data[200] ^= 0x01  # one bit of one vertex coordinate
    (tmp_path / "rail2.stl").write_bytes(bytes(data))
    (tmp_path / "handle_collision.stl").unlink()
    (tmp_path / "old_part.stl").write_bytes(b"")
    assert stale_meshes(model, tmp_path) == ["handle_collision.stl", "old_part.stl", "rail2.stl"]


def test_meshes_command_writes_both_arms_as_committed(tmp_path):
    from meii_model_cli.commands.meshes import command

    result = CliRunner().invoke(command, ["--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for arm in ARMS:
        assert sorted(p.name for p in (tmp_path / arm).iterdir()) == sorted(
            p.name for p in committed_mesh_dir(arm).glob("*.stl")
        )
        for path in (tmp_path / arm).iterdir():
            assert path.read_bytes() == (committed_mesh_dir(arm) / path.name).read_bytes()


def test_committed_mesh_dir_rejects_an_unknown_arm():
    with pytest.raises(InputError, match="'middle'.*right, left"):
        committed_mesh_dir("middle")


# --------------------------------------------------------------------------------------
# Dimensions: the parts meet where the paper's frames say (Table 5, Section 4).


def _visual(written, name):
    return written["right"][f"{name}.stl"]


def test_base_post_carries_the_block_over_the_slide_travel(written):
    post = _visual(written, "base")
    q4_lo, q4_hi = FIELD_RANGES["slide_height"]
    lo, hi = post.bounds[:, 1]
    assert lo <= q4_lo - SIZES.block_half_height and hi >= q4_hi + SIZES.block_half_height


def test_base_block_reaches_the_abduction_face_at_a1(written):
    # 2_3T: frame 3 is a1 along x of frame 2; the block ends there.
    assert _visual(written, "base_block").bounds[1, 0] == pytest.approx(KIN.a1, abs=FLOAT32_TOL)


def test_upper_arm_spans_from_frame_3_to_the_elbow(written):
    lower, upper = _visual(written, "upper_arm").bounds
    elbow = np.array([KIN.a2, -KIN.a3, 0.0])  # 3_4T
    assert np.all(lower <= 0) and np.all(upper >= 0)
    assert np.all(lower < elbow) and np.all(elbow < upper)
    # The elbow housing is centred on the elbow axis: the farthest point forward is a2 + its
    # radius.
    assert upper[0] == pytest.approx(KIN.a2 + SIZES.elbow_housing_radius, abs=DIMENSION_TOL)


def test_forearm_reaches_the_forearm_ring_and_the_counterweight_bar(written):
    lower, upper = _visual(written, "forearm").bounds
    q7_max = FIELD_RANGES["counterweight"][1]
    # 4_5T: the pronation race sits just behind frame 5 at x = a4.
    assert KIN.a4 - 0.02 < upper[0] <= KIN.a4
    # 4_4'T: the bar is at z = a42 and runs back past -a41 - q7 for the whole travel.
    assert upper[2] == pytest.approx(KIN.a42 + SIZES.counterweight_bar_radius, abs=3e-3)
    assert lower[0] < -KIN.a41 - q7_max


def test_counterweight_disc_has_the_section_4_inertia(written):
    """The disc is sized from Section 4: at its mass, its inertia is the paper's (2 %: the
    48-gon is slightly smaller than the circle)."""
    mesh = _visual(written, "counterweight")
    props = MASS_PROPERTIES["4'"]
    inertia = mesh.moment_inertia * props.mass / mesh.volume
    assert np.allclose(np.diag(inertia), np.diag(props.com_inertia), rtol=0.02)
    assert np.allclose(mesh.center_mass, props.com, atol=FLOAT32_TOL)


def test_forearm_ring_has_radius_R(written):
    mesh = _visual(written, "wrist_base")
    outer = _radial(mesh.vertices).max()
    assert outer == pytest.approx(KIN.R + SIZES.ring_thickness / 2, abs=DIMENSION_TOL)
    # The ring is in the y-z plane of frame 5 (Fig. 4); the flange and spokes are behind it.
    ring = mesh.vertices[_radial(mesh.vertices) > KIN.R - 0.002]
    assert np.abs(ring[:, 0]).max() == pytest.approx(SIZES.ring_width / 2, abs=FLOAT32_TOL)
    assert mesh.bounds[1, 0] == pytest.approx(SIZES.ring_width / 2, abs=FLOAT32_TOL)


def test_slider_holds_the_rail_line_and_its_pivot(written):
    lower, upper = _visual(written, "slider1").bounds
    # 6_9T: the rail runs along x at z = -a6; 5_6T: the slider turns about its z axis.
    assert lower[2] < -KIN.a6 < 0 < upper[2]
    assert lower[0] < 0 < upper[0] and lower[1] < 0 < upper[1]


def test_rail_ends_at_its_bearing_and_covers_the_travel(written):
    lower, upper = _visual(written, "rail1").bounds
    assert upper[0] == pytest.approx(0.0, abs=FLOAT32_TOL)  # the tip is B_i, the frame's origin
    length = -lower[0]
    assert length == pytest.approx(rail_length(MASS_PROPERTIES["9"]), abs=FLOAT32_TOL)
    assert length == pytest.approx(2 * 0.0880388, abs=1e-6)  # Section 4: COM at x = -0.088
    # At every rail length l in travel the slider block (at x = -l in the rail frame, 6_9T)
    # lies on the rail: the rail never leaves its slider.
    rail = ACTUATED["rail1_translation"]
    for travel in (rail.lower, rail.upper):
        assert -length <= -travel - SIZES.slider_half and -travel + SIZES.slider_half <= 0


def test_bearing_housing_is_centred_on_B1(written):
    mesh = _visual(written, "bearing_housing1")
    assert np.allclose(mesh.bounds.mean(axis=0), 0.0, atol=FLOAT32_TOL)
    assert np.max(np.linalg.norm(mesh.vertices, axis=1)) == pytest.approx(SIZES.bearing_radius)


def test_wrist_ring_has_radius_r_and_passes_through_the_bearings(written):
    from meii_model.kinematics.serial import ring_attachment_points

    mesh = _visual(written, "wrist_ring")
    upper_half = mesh.vertices[mesh.vertices[:, 1] > 0]  # no housing or handle bar there
    radius = _radial(upper_half)
    half = SIZES.wrist_ring_thickness / 2
    assert radius.max() == pytest.approx(KIN.r + half, abs=DIMENSION_TOL)
    assert radius.min() == pytest.approx(KIN.r - half, abs=DIMENSION_TOL)
    # Every bearing point 13b_i (errata 3) is within the ring's section.
    for point in ring_attachment_points(KIN):
        nearest = np.min(np.linalg.norm(mesh.vertices - point, axis=1))
        assert nearest < math.hypot(half, SIZES.wrist_ring_width / 2) + 2e-3


def test_wrist_ring_carries_the_handle_over_its_travel(written):
    lower, upper = _visual(written, "wrist_ring").bounds
    q18_lo, q18_hi = FIELD_RANGES["handle_position"]
    # 13_14T: frame 14 at (a10 + q18, -a9, 0); the bar's top is at y = -a9.
    assert upper[0] >= KIN.a10 + q18_hi + SIZES.handle_carriage_half_x
    assert lower[0] <= KIN.a10 + q18_lo - SIZES.handle_carriage_half_x


def test_handle_grip_matches_the_section_4_com(written):
    mesh = _visual(written, "handle")
    length, radius = grip_size(MASS_PROPERTIES["14"])
    assert mesh.bounds[1, 1] == pytest.approx(2 * 0.06844240, abs=FLOAT32_TOL)  # COM y = 0.068
    assert length == pytest.approx(mesh.bounds[1, 1])
    assert 0.01 < radius < 0.025  # a hand grip, 20-50 mm across
    assert mesh.bounds[1, 0] == pytest.approx(max(radius, SIZES.handle_carriage_half_x), abs=1e-3)


# --------------------------------------------------------------------------------------
# The left arm: M v in the body frame, outward normals.


def test_left_meshes_are_the_right_mirrored(written):
    for name, right in written["right"].items():
        left = written["left"][name]
        assert np.array_equal(
            np.sort(left.triangles.reshape(-1, 3), axis=0),
            np.sort((right.triangles @ MIRROR).reshape(-1, 3), axis=0),
        ), name
        # Triangle by triangle: the mirrored triangle, wound the other way round.
        assert np.allclose(left.triangles, right.triangles[:, ::-1] @ MIRROR, atol=0), name
        assert np.allclose(left.face_normals, right.face_normals @ MIRROR, atol=1e-12), name
        assert left.is_winding_consistent and left.volume == pytest.approx(right.volume), name


def test_left_normals_point_outward(written):
    """Outward: the normals of a convex hull point away from its centroid."""
    for name, mesh in written["left"].items():
        if name.endswith("_collision.stl"):
            centre = mesh.vertices.mean(axis=0)
            outward = np.einsum("fk,fk->f", mesh.face_normals, mesh.triangles_center - centre)
            assert np.all(outward > 0), name


# --------------------------------------------------------------------------------------
# The user's own meshes.


def _user_folder(model, path):
    """A folder of 'CAD' meshes: the generated ones, the rail 1 mesh replaced by a box."""
    write_meshes(model, path)
    cad = trimesh.creation.box(extents=[0.15, 0.01, 0.012])
    (path / "rail1.stl").write_bytes(stl_bytes(cad))
    return path


def test_user_meshes_are_used_by_file_name(models, tmp_path):
    model = models["right"]
    user = _user_folder(model, tmp_path / "cad")
    out = tmp_path / "out"
    written_paths = write_meshes(model, out, mesh_dir=user)
    assert {p.name for p in written_paths} == set(generate_meshes(model))
    for path in written_paths:
        assert path.read_bytes() == (user / path.name).read_bytes()


def test_a_missing_user_collision_mesh_becomes_the_hull_of_the_visual(models, tmp_path):
    model = models["right"]
    user = _user_folder(model, tmp_path / "cad")
    (user / "rail1_collision.stl").unlink()
    write_meshes(model, tmp_path / "out", mesh_dir=user)
    hull = _read((tmp_path / "out" / "rail1_collision.stl").read_bytes())
    cad = _read((user / "rail1.stl").read_bytes())
    assert hull.is_convex and hull.volume == pytest.approx(cad.volume)
    assert np.allclose(hull.bounds, collision_hull(cad).bounds)


def test_user_meshes_replace_only_the_bodies_they_are_given_for(models, tmp_path):
    """One part replaced: the forearm's visual mesh alone (its collision mesh becomes its
    hull); the wrist ring's collision mesh alone (its visual stays generated); every other
    file is the generated one, byte for byte."""
    model = models["left"]
    user = tmp_path / "cad"
    user.mkdir()
    forearm = trimesh.creation.box(extents=[0.2, 0.05, 0.05])
    ring = trimesh.creation.cylinder(radius=0.06, height=0.01)
    (user / "forearm.stl").write_bytes(stl_bytes(forearm))
    (user / "wrist_ring_collision.stl").write_bytes(stl_bytes(ring))
    out = tmp_path / "out"
    written = write_meshes(model, out, mesh_dir=user)
    generated = {name: stl_bytes(mesh) for name, mesh in generate_meshes(model).items()}
    assert sorted(p.name for p in written) == sorted(generated)
    users = {"forearm.stl", "wrist_ring_collision.stl"}
    for name in users:
        assert (out / name).read_bytes() == (user / name).read_bytes()
    hull = _read((out / "forearm_collision.stl").read_bytes())
    assert np.allclose(hull.bounds, collision_hull(forearm).bounds)
    for name in set(generated) - users - {"forearm_collision.stl"}:
        assert (out / name).read_bytes() == generated[name], name


def test_a_mesh_folder_holding_no_bodys_mesh_is_refused(models, tmp_path):
    user = tmp_path / "cad"
    user.mkdir()
    (user / "Forearm.STL").write_bytes(stl_bytes(trimesh.creation.box(extents=[0.2, 0.05, 0.05])))
    with pytest.raises(InputError, match="holds none of the bodies' meshes"):
        write_meshes(models["left"], tmp_path / "out", mesh_dir=user)


def test_a_user_mesh_in_millimetres_is_refused(models, tmp_path):
    model = models["right"]
    user = _user_folder(model, tmp_path / "cad")
    (user / "rail1.stl").write_bytes(stl_bytes(trimesh.creation.box(extents=[150, 10, 12])))
    with pytest.raises(InputError, match="rail1.*millimetres"):
        write_meshes(model, tmp_path / "out", mesh_dir=user)


def test_a_user_file_that_is_not_an_stl_is_refused(models, tmp_path):
    model = models["right"]
    user = _user_folder(model, tmp_path / "cad")
    (user / "handle.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    with pytest.raises(InputError, match="handle"):
        write_meshes(model, tmp_path / "out", mesh_dir=user)


def test_a_user_mesh_folder_that_does_not_exist_is_refused(models, tmp_path):
    with pytest.raises(InputError, match="not a directory"):
        write_meshes(models["right"], tmp_path / "out", mesh_dir=tmp_path / "nowhere")
