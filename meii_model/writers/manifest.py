"""``manifest.json``: what a build folder holds and how its names map between formats.

Written last by ``meii-model build`` so that it can carry the SHA-256 of every other file. It
records, in SI units:

- ``format_version`` (the layout's, ``meii_model/files/schemas/manifest.schema.json``), ``arm``,
  ``tool``, ``version``, ``mirror_plane_normal`` (docs/conventions.md);
- ``parameters``: every Table 5 value and the Section 4 mass properties of this build's bodies,
  each with its source;
- ``subject``: the subject's settings (the fields of ``SubjectSettings``, rad and m);
- ``coordinates``: q1..q18 with their type, unit, range, default, role and dynamics, and the
  names of the URDF joint and the OpenSim coordinate that carry them, and the MuJoCo joint
  with its ``qpos`` and ``dof`` addresses in the MJCF (qpos follows the tree, not q1..q18);
- ``frames``: every Table 7 frame, keyed by :func:`frame_key` ("4p" for 4', the key used in
  every JSON file) -> its label, URDF link, OpenSim body, MJCF body;
- ``closures``: the loop closures of the wrist, their points and their names in each format;
- ``up``: the up axis of the URDF and the MJCF ("y", or "z": rooted in a +z-up frame);
- ``wrist_friction``: where the .osim and the MJCF carry Table 2's wrist rows ("exact": on
  the auxiliary wrist body; "rails": their per-rail equivalent), and with "exact"
  ``wrist_body`` (its name, weld, share of the ring's mass and point on the ring) and
  ``auxiliary_coordinates``: its six coordinates, each marked ``"role": "auxiliary"`` with
  the RPS variable it is, its range, default, friction and its names and addresses in the
  .osim and the MJCF (after q1..q18's);
- ``files``: role -> relative path and SHA-256;
- ``xacro_args``: the xacro arguments that expand the build's xacro file into its URDF.

The same model and files give the same bytes: keys sorted, indent 2, numbers as JSON floats
(the exact shortest repr, with round-off below ``ZERO_SNAP`` written as 0), no timestamps.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from meii_model import __version__
from meii_model.errors import InputError, cut, shown
from meii_model.robot import physics
from meii_model.robot.model import RobotModel, build_model, check_arm
from meii_model.robot.subject import SubjectSettings, settings_fields
from meii_model.writers import FORMAT_FILES, xacro
from meii_model.writers._format import ZERO_SNAP, WriteOptions

MANIFEST_NAME = "manifest.json"
#: The version of the manifest's layout (its JSON Schema, meii_model/files/schemas/): the major
#: number changes when a key is removed or changes meaning, the minor when one is added.
FORMAT_VERSION = "1.1"
DEFAULT_OPTIONS = WriteOptions()
TOOL = "meii-model"

MESH_ROLE_PREFIX = "mesh:"

#: Keys every manifest holds; :func:`read_manifest` rejects a file that lacks one.
REQUIRED_KEYS = (
    "arm", "closures", "coordinates", "files", "frames", "mirror_plane_normal", "parameters",
    "subject", "tool", "version", "xacro_args",
)  # fmt: skip

#: Table 5 (m, rad): name in the manifest -> (attribute of KinematicParams, source).
TABLE5: dict[str, tuple[str, str]] = {
    **{name: (name, "paper Table 5") for name in (
        "a0", "a2", "a3", "a4", "a5", "a6", "R", "r", "alpha5", "a7", "a8", "a9", "a10",
        "a41", "a42",
    )},
    "a1": ("a1", "paper Table 5 (the d1 of 2_3T, errata 14)"),
    "alpha12": ("alpha12", "paper Table 5 (20 pi / 180)"),
    "alpha13": ("alpha13", "paper Table 5 (5 pi / 180)"),
    "a56": ("a56", "paper Table 5 (a5 - a6, errata 7)"),
}  # fmt: skip
_ANGLES = {"alpha5", "alpha12", "alpha13"}


def frame_key(frame: str) -> str:
    """The manifest's key of a Table 7 frame label: "4'" -> "4p" (JSON-friendly)."""
    return frame.replace("'", "p")


def number(value) -> float:
    """A JSON float: exact, with -0 and round-off below ``ZERO_SNAP`` written as 0.0."""
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"manifest: non-finite number {x}")
    return 0.0 if abs(x) < ZERO_SNAP else x


def _vector(values) -> list:
    return [number(v) for v in np.ravel(values)]


def _matrix(values) -> list:
    return [_vector(row) for row in np.asarray(values)]


def _parameters(model: RobotModel) -> dict:
    kin = model.params.kin
    table5 = {
        key: {"value": number(getattr(kin, attr)), "unit": "rad" if key in _ANGLES else "m",
              "source": source}
        for key, (attr, source) in TABLE5.items()
    }  # fmt: skip
    for suffix, index in (("prime", 1), ("double_prime", 2)):
        sign = "-" if index == 1 else "+"
        for name, values in (("alpha5", kin.alpha5_i), ("alpha13", kin.alpha13_i)):
            table5[f"{name}_{suffix}"] = {
                "value": number(values[index]), "unit": "rad",
                "source": f"paper Table 5 ({name} {sign} 2 pi / 3)",
            }  # fmt: skip
    mirrored = " mirrored through z = 0 (docs/conventions.md)" if model.arm == "left" else ""
    mass = {}
    for body in model.bodies:
        if body.inertial is None or body.frame is None:
            continue
        mass[frame_key(body.frame)] = {
            "body": body.name,
            "mass": number(body.inertial.mass),
            "com": _vector(body.inertial.com),
            "inertia": _matrix(body.inertial.inertia),
            "units": {"mass": "kg", "com": "m", "inertia": "kg m^2"},
            "source": f"paper Section 4, frame {body.frame}, in the body frame{mirrored}; "
            "inertia about the COM, converted from the printed origin tensor (docs/errata.md "
            "item 18)",
        }
    return {"table5": table5, "mass_properties": mass}


def _coordinates(model: RobotModel) -> list[dict]:
    address = {name: k for k, name in enumerate(model.depth_first_coordinates)}
    return [
        {
            "q": c.q, "name": c.name, "type": c.kind,
            "unit": c.unit,
            "range": [number(c.lower), number(c.upper)], "default": number(c.default),
            "role": c.role, "locked": c.locked,
            "effort": number(c.effort), "velocity": number(c.velocity),
            "damping": number(c.damping), "friction": number(c.friction),
            "description": c.description,
            "urdf_joint": c.name, "osim_coordinate": c.name,
            "mjcf_joint": c.name, "mjcf_qpos_address": address[c.name],
            "mjcf_dof_address": address[c.name],
        }
        for c in model.coordinates
    ]  # fmt: skip


def _auxiliary_coordinates(model: RobotModel) -> list[dict]:
    """The auxiliary wrist body's coordinates, after q1..q18 in the MJCF's qpos."""
    wrist = physics.wrist_body(model)
    friction = {row.variable: row for row in wrist.friction}
    start = len(model.depth_first_coordinates)
    out = []
    for k, c in enumerate(wrist.coordinates):
        row = friction.get(c.name)
        out.append({
            "name": c.name, "variable": c.variable, "type": c.kind, "unit": c.unit,
            "range": [number(c.lower), number(c.upper)], "default": number(c.default),
            "role": physics.AUXILIARY, "locked": False,
            "damping": number(row.viscous if row else 0.0),
            "friction": number(row.static if row else 0.0),
            "description": c.description,
            "osim_coordinate": c.name, "mjcf_joint": c.name,
            "mjcf_qpos_address": start + k, "mjcf_dof_address": start + k,
        })  # fmt: skip
    return out


def _wrist_body(model: RobotModel) -> dict:
    wrist = physics.wrist_body(model)
    return {
        "name": wrist.name, "parent": wrist.parent, "ring": wrist.ring,
        "osim_body": wrist.name, "mjcf_body": wrist.name,
        "osim_constraint": wrist.weld, "mjcf_equality": wrist.weld,
        "mass_fraction": number(physics.WRIST_MASS_FRACTION),
        "ring_centre": _vector(wrist.centre),
        "description": "auxiliary body on the RPS variables (Eq. 1), welded to the ring at "
        "the RPS ring centre; it carries Table 2's wrist rows on wrist_alpha and wrist_beta "
        "and mass_fraction of the ring's mass and inertia, which the ring gives up",
    }  # fmt: skip


def _frames(model: RobotModel, options: WriteOptions) -> dict[str, dict]:
    out = {}
    for body in model.bodies:
        if body.frame is None:
            continue
        ground = body.frame == "0"
        out[frame_key(body.frame)] = {
            "table7": body.frame,
            "description": body.description,
            "urdf_link": options.frame0_link() if ground else body.name,
            "osim_body": "ground" if ground else body.name,
            "mjcf_body": options.frame0_link() if ground else body.name,
        }
    return out


def _closures(model: RobotModel) -> list[dict]:
    return [
        {
            "name": c.name,
            "urdf_links": [c.frame_1, c.frame_2],
            "bodies": [c.body_1, c.body_2],
            "points": [_vector(c.point_1), _vector(c.point_2)],
            "osim_constraint": c.name,
            "mjcf_equality": c.name, "mjcf_sites": [c.frame_1, c.frame_2],
        }
        for c in model.closures
    ]


def _subject(model: RobotModel) -> dict[str, float]:
    """The settings in SI (rad, m); xc resolved to the neutral pose's value when unset."""
    settings = model.subject.as_dict()
    settings["xc"] = model.neutral_xc
    return {key: number(value) for key, value in settings.items()}


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (a regular file only: a FIFO is refused, not waited on)."""
    from meii_model.files.reading import open_regular

    digest = hashlib.sha256()
    with open_regular(path, str(path)) as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_role(relative: str, options: WriteOptions = DEFAULT_OPTIONS) -> str:
    """The role of a file in ``files``: ``urdf`` ... ``osim``, ``mesh:<file>``, or its path."""
    if relative in FORMAT_FILES:
        return FORMAT_FILES[relative]
    folder, _, name = relative.rpartition("/")
    if folder == options.mesh_dir:
        return f"{MESH_ROLE_PREFIX}{name}"
    return relative


def files_entry(out_dir: Path, files, options: WriteOptions = DEFAULT_OPTIONS) -> dict:
    """role -> {"path", "sha256"} for ``files`` (paths inside ``out_dir``, or None: every
    file in ``out_dir`` except the manifest)."""
    out_dir = Path(out_dir)
    if files is None:
        files = [p for p in out_dir.rglob("*") if p.is_file() and p.name != MANIFEST_NAME]
    entry = {}
    for path in sorted(Path(p) for p in files):
        full = path if path.is_absolute() else out_dir / path
        relative = full.relative_to(out_dir).as_posix()
        if relative == MANIFEST_NAME:
            continue
        role = file_role(relative, options)
        if role in entry:
            raise ValueError(f"manifest: two files for role {role!r}")
        entry[role] = {"path": relative, "sha256": file_sha256(full)}
    return entry


def manifest_dict(
    model: RobotModel, out_dir: Path, options: WriteOptions = DEFAULT_OPTIONS, files=None
) -> dict:
    """The manifest of ``model`` built into ``out_dir`` (see the module docstring)."""
    wrist = {"wrist_friction": options.wrist_friction}
    if options.exact_wrist_friction:
        wrist["wrist_body"] = _wrist_body(model)
        wrist["auxiliary_coordinates"] = _auxiliary_coordinates(model)
    return {
        **wrist,
        "format_version": FORMAT_VERSION,
        "arm": model.arm,
        "tool": TOOL,
        "version": __version__,
        "robot_name": model.robot_name,
        "units": {"length": "m", "angle": "rad", "mass": "kg", "inertia": "kg m^2",
                  "effort": "N m (revolute), N (prismatic)",
                  "velocity": "rad/s (revolute), m/s (prismatic)",
                  "damping": "N m s/rad", "friction": "N m"},
        "parameters": _parameters(model),
        "subject": _subject(model),
        "mirror_plane_normal": _vector(model.mirror_plane_normal),
        "coordinates": _coordinates(model),
        "frames": _frames(model, options),
        "up": options.up,
        "closures": _closures(model),
        "files": files_entry(out_dir, files, options),
        "xacro_args": xacro.xacro_args(model, options),
    }  # fmt: skip


def to_bytes(manifest: dict) -> bytes:
    """Sorted keys, indent 2, UTF-8, final newline; NaN and infinity refused."""
    text = json.dumps(manifest, sort_keys=True, indent=2, allow_nan=False, ensure_ascii=False)
    return (text + "\n").encode("utf-8")


def write(
    model: RobotModel, out_dir: Path, options: WriteOptions = DEFAULT_OPTIONS, files=None
) -> list[Path]:
    """Write ``out_dir/manifest.json`` over ``files`` (None: every other file in out_dir)."""
    out_dir = Path(out_dir)
    path = out_dir / MANIFEST_NAME
    path.write_bytes(to_bytes(manifest_dict(model, out_dir, options, files)))
    return [path]


def read_manifest(directory: str | Path) -> dict:
    """The manifest of a build folder; InputError when it is absent or not a manifest."""
    from meii_model.writers.manifest_check import check_structure, read_manifest_file

    directory = Path(directory)
    path = directory / MANIFEST_NAME
    if not directory.is_dir():
        raise InputError(f"build folder {directory}: not found or not a folder")
    data = read_manifest_file(directory)  # a regular file, bounded in size and depth
    missing = [key for key in REQUIRED_KEYS if key not in data]
    if missing:
        raise InputError(f"{path}: missing keys {', '.join(missing)}")
    if data["tool"] != TOOL:
        raise InputError(f"{path}: tool = {data['tool']!r}; expected {TOOL!r}")
    check_structure(data, path)
    return data


def model_from_manifest(data: dict) -> RobotModel:
    """The model a build was written from, rebuilt from its manifest's ``arm`` and
    ``subject`` (every field of ``SubjectSettings``, SI); InputError for an unknown arm, a
    subject key that is missing or unknown, or a value that is not a number."""
    arm = check_arm(data.get("arm"), f"{MANIFEST_NAME}: arm =")
    subject = data.get("subject")
    if not isinstance(subject, dict):
        raise InputError(f"{MANIFEST_NAME}: subject is not an object of settings")
    known = settings_fields()
    unknown = sorted(set(subject) - set(known))
    missing = [key for key in known if key not in subject]
    if unknown or missing:
        parts = [f"unknown key {', '.join(map(repr, unknown))}" if unknown else "",
                 f"missing key {', '.join(map(repr, missing))}" if missing else ""]  # fmt: skip
        raise InputError(f"{MANIFEST_NAME} subject: {'; '.join(p for p in parts if p)} "
                         f"(the settings are {', '.join(known)})")  # fmt: skip
    for key, value in subject.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{MANIFEST_NAME} subject: {cut(key)} = {shown(value)} "
                             "is not a number")  # fmt: skip
    return build_model(arm, SubjectSettings(**{key: float(subject[key]) for key in known}))


__all__ = [
    "FORMAT_FILES", "FORMAT_VERSION", "MANIFEST_NAME", "file_role", "file_sha256", "frame_key",
    "manifest_dict", "model_from_manifest", "read_manifest", "to_bytes", "write",
]  # fmt: skip
