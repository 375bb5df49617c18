"""Meshes read from a folder the user gave are checked before they are used.

- :func:`load_stl`: a readable binary or ASCII STL with at least one triangle and finite
  vertices, or an InputError naming the file (an empty or corrupt mesh is never drawn as
  nothing, nor copied into a build);
- :func:`check_listed_meshes`: a build folder's meshes have the SHA-256 its manifest lists
  (a mesh of the other arm, or edited, is refused before drawing);
- :func:`check_arm_meshes`: a folder without a manifest (``meii-model meshes``) holds no
  generated mesh of the other arm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meii_model.errors import InputError


def load_stl(path: Path, what: str):
    """The triangle mesh of the STL file ``path`` (InputError when it is not a usable one)."""
    import trimesh

    path = Path(path)
    try:
        if path.stat().st_size == 0:
            raise InputError(f"{what} {path}: empty file, not an STL mesh")
        mesh = trimesh.load_mesh(path, file_type="stl")
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds for a bad file
        raise InputError(f"{what} {path}: not a readable STL ({type(exc).__name__})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{what} {path}: no triangles; not a usable mesh")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{what} {path}: vertices that are NaN or infinite")
    return mesh


def check_listed_meshes(directory: Path, manifest: dict, prefix: str) -> None:
    """Every mesh the manifest lists has its recorded SHA-256."""
    from meii_model.manifest_check import inside
    from meii_model.writers.manifest import file_sha256

    for role, entry in sorted(manifest["files"].items()):
        if not role.startswith(prefix):
            continue
        path = inside(Path(directory), entry["path"], f"files.{role}")
        if not path.is_file():
            raise InputError(f"{path}: listed in the manifest but missing; rebuild the folder")
        if file_sha256(path) != entry["sha256"]:
            raise InputError(f"{path}: differs from the mesh the build wrote (SHA-256 of "
                             "manifest.json); rebuild the folder")  # fmt: skip


def check_arm_meshes(model, mesh_dir: Path) -> None:
    """Refuse a mesh of ``mesh_dir`` that is the other arm's generated mesh."""
    from meii_model.meshes import generate_meshes, stl_bytes
    from meii_model.model import ARMS, build_model

    mesh_dir = Path(mesh_dir)
    own = None
    for body in model.bodies:
        if body.mesh is None or not (mesh_dir / body.mesh).is_file():
            continue
        data = (mesh_dir / body.mesh).read_bytes()
        if own is None:
            own = {k: stl_bytes(m) for k, m in generate_meshes(model).items()}
            other_arm = next(a for a in ARMS if a != model.arm)
            other = {k: stl_bytes(m) for k, m in generate_meshes(build_model(other_arm)).items()}
        if data != own.get(body.mesh) and data == other.get(body.mesh):
            raise InputError(f"mesh {mesh_dir / body.mesh}: is the {other_arm} arm's mesh; "
                             f"this is the {model.arm} arm (--arm)")  # fmt: skip


__all__ = ["check_arm_meshes", "check_listed_meshes", "load_stl"]
