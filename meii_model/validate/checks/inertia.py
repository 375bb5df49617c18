"""Masses, centres of mass and inertias: equal in every file to the corrected Section 4, and
physical.

Read from the URDF (parsed), the expanded xacro (parsed), the ``.osim`` twice (OpenSim's API
and the XML), the MJCF (parsed) and the manifest; compared with
``meii_model.params.MASS_PROPERTIES``: the printed mass and COM, and the inertia about the
COM converted from the printed origin tensor (``MassProperties.com_inertia``, docs/errata.md
item 18; the handle in frame 14 and frame 12 massless, items 15 and 16), mirrored for the
left arm (COM z, Ixz and Iyz negated: M I M with M = diag(1, 1, -1)). Exact
(``MASS_RELATIVE`` = 0): the files hold those doubles digit for digit. A file with the
printed (origin) tensor fails. Bodies the paper gives no mass (frames 0, 1, 2, 12, helper and
closure links) must be massless, or, in the URDF, xacro and MJCF, carry exactly the stated
stand-in inertial (``model.Inertial.stand_in``, docs/urdf.md). In a .osim and an MJCF with
the auxiliary wrist body (``physics.wrist_body``), the ring (frame 13) holds the share of its
Section 4 values the body does not, and the body the rest, both exactly. Every file's total
mass must be the model's within ``tolerances.TOTAL_MASS`` (the stand-ins add at most 12e-9
kg).

Then every inertia read must be physically valid, which OpenSim does not check: positive
mass, positive definite, principal moments obeying the triangle inequality.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from lxml import etree

from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.serial import FRAMES
from meii_model.params import MASS_PROPERTIES
from meii_model.robot.model import MIRROR, STAND_IN_INERTIA, STAND_IN_MASS, mirror_inertia
from meii_model.validate import tolerances
from meii_model.validate.context import Context, first_line
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers.manifest import frame_key

GROUP = "inertia"
INERTIA_NAMES = (("Ixx", 0, 0), ("Iyy", 1, 1), ("Izz", 2, 2), ("Ixy", 0, 1), ("Ixz", 0, 2),
                 ("Iyz", 1, 2))  # fmt: skip


@dataclass(frozen=True, eq=False)
class MassData:
    """One body's mass (kg), COM (m) and inertia about the COM in the body frame (kg m^2)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @property
    def massless(self) -> bool:
        return self.mass == 0 and not np.any(self.com) and not np.any(self.inertia)


MASSLESS = MassData(0.0, np.zeros(3), np.zeros((3, 3)))
STAND_IN = MassData(STAND_IN_MASS, np.zeros(3), STAND_IN_INERTIA * np.eye(3))
#: The files whose massless links carry the stand-in (the readers' labels start so).
STAND_IN_FILES = ("meii_exo.urdf", "meii_exo.xml")


def is_stand_in(data: MassData | None) -> bool:
    return data is not None and compare_equal(data, STAND_IN)


def compare_equal(a: MassData, b: MassData) -> bool:
    return (a.mass == b.mass and np.array_equal(a.com, b.com)
            and np.array_equal(a.inertia, b.inertia))  # fmt: skip


def expected_mass(label: str, arm: str) -> MassData:
    """What every file must hold for Table 7 frame ``label``: Section 4's mass and COM and
    the COM tensor converted from the printed one (docs/errata.md item 18); massless where
    the paper gives nothing."""
    props = MASS_PROPERTIES.get(label)
    if props is None:
        return MASSLESS
    com, inertia = np.array(props.com, float), props.com_inertia
    if arm == "left":
        com, inertia = MIRROR @ com, mirror_inertia(inertia)
    return MassData(props.mass, com, inertia)


# --------------------------------------------------------------------------------------
# Readers: body name -> MassData (None for a URDF link without <inertial>).


def _floats(text: str | None, count: int, what: str) -> np.ndarray:
    values = np.array([float(v) for v in (text or "").split()], dtype=float)
    if values.shape != (count,):
        raise ValueError(f"{what} = {text!r}: expected {count} numbers")
    return values


def _symmetric(xx, yy, zz, xy, xz, yz) -> np.ndarray:
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


def read_urdf(root: etree._Element) -> dict[str, MassData | None]:
    """Every ``<link>``'s inertial. A rotated inertial frame (rpy) is turned into the link
    frame, I = R I' R^T."""
    out: dict[str, MassData | None] = {}
    for link in root.findall("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        if inertial is None:
            out[name] = None
            continue
        origin = inertial.find("origin")
        xyz = _floats(origin.get("xyz", "0 0 0") if origin is not None else "0 0 0", 3, "xyz")
        rpy = _floats(origin.get("rpy", "0 0 0") if origin is not None else "0 0 0", 3, "rpy")
        mass = float(inertial.find("mass").get("value"))
        el = inertial.find("inertia")
        local = _symmetric(*(float(el.get(k, "0")) for k in ("ixx", "iyy", "izz", "ixy", "ixz",
                                                             "iyz")))  # fmt: skip
        if np.any(rpy):
            rot = rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])
            local = rot @ local @ rot.T
            local = (local + local.T) / 2  # symmetric as written, not off by round-off
        out[name] = MassData(mass, xyz, local)
    return out


def read_mjcf(root: etree._Element) -> dict[str, MassData | None]:
    """Every ``<body>``'s ``<inertial>`` (pos, mass, fullinertia "Ixx Iyy Izz Ixy Ixz Iyz";
    a ``quat`` turns it into the body frame)."""
    out: dict[str, MassData | None] = {}
    for body in root.iter("body"):
        inertial = body.find("inertial")
        if inertial is None:
            out[body.get("name")] = None
            continue
        com = _floats(inertial.get("pos", "0 0 0"), 3, "pos")
        if inertial.get("fullinertia") is not None:
            local = _symmetric(*_floats(inertial.get("fullinertia"), 6, "fullinertia"))
        else:
            local = np.diag(_floats(inertial.get("diaginertia"), 3, "diaginertia"))
        if inertial.get("quat") is not None:
            w, x, y, z = _floats(inertial.get("quat"), 4, "quat")
            rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
            local = rot @ local @ rot.T
        out[body.get("name")] = MassData(float(inertial.get("mass")), com, local)
    return out


def read_osim_xml(root: etree._Element) -> dict[str, MassData]:
    """Every ``<Body>`` of the BodySet: mass, mass_center, inertia "Ixx Iyy Izz Ixy Ixz Iyz"."""
    out = {}
    for body in root.iterfind("Model/BodySet/objects/Body"):
        name = body.get("name")
        mass = float(body.findtext("mass", "0"))
        com = _floats(body.findtext("mass_center", "0 0 0"), 3, f"{name} mass_center")
        inertia = _floats(body.findtext("inertia", "0 0 0 0 0 0"), 6, f"{name} inertia")
        out[name] = MassData(mass, com, _symmetric(*inertia))
    return out


def read_osim_api(engine) -> dict[str, MassData]:
    """Every body as OpenSim holds it after loading: getMass, getMassCenter, getInertia."""
    out = {}
    for name, body in engine.bodies.items():
        inertia = body.getInertia()
        moments, products = inertia.getMoments().to_numpy(), inertia.getProducts().to_numpy()
        out[name] = MassData(
            float(body.getMass()), body.getMassCenter().to_numpy().copy(),
            _symmetric(*moments, *products),
        )  # fmt: skip
    return out


def read_manifest(manifest: dict) -> dict[str, MassData]:
    """``parameters.mass_properties``: keyed by body name."""
    out = {}
    for entry in manifest["parameters"]["mass_properties"].values():
        out[entry["body"]] = MassData(
            float(entry["mass"]), np.array(entry["com"], float), np.array(entry["inertia"], float)
        )
    return out


# --------------------------------------------------------------------------------------
# Comparison.


def _relative(value: float, expected: float) -> float:
    if value == expected:
        return 0.0
    if expected == 0 or not np.isfinite(value):
        return np.inf
    return abs(value - expected) / abs(expected)


def _quantities(data: MassData):
    yield "mass", data.mass
    for axis, v in zip("xyz", data.com, strict=True):
        yield f"com {axis}", float(v)
    for name, i, j in INERTIA_NAMES:
        yield name, float(data.inertia[i, j])


def compare(found: MassData, expected: MassData):
    """(quantity, found value, expected value, relative error) of each of the 10 numbers."""
    pairs = zip(_quantities(found), _quantities(expected), strict=True)
    return [(q, v, e, _relative(v, e)) for (q, v), (_, e) in pairs]


def _of(inertial) -> MassData:
    return MassData(inertial.mass, np.asarray(inertial.com, float), np.asarray(inertial.inertia))


def _check_source(ctx: Context, file: str, bodies: dict, name_of: Callable[[str], str],
                  wrist=None):  # fmt: skip
    """One row: every Table 7 frame's body in ``bodies`` vs :func:`expected_mass`; the others
    massless (or the stand-in, in the files that carry it). ``wrist``: the auxiliary wrist
    body the file carries, which takes its share of the ring's."""
    failures, worst, details = [], 0.0, {}
    stand_ins = file.startswith(STAND_IN_FILES)
    mirrored = " (mirrored for the left arm)" if ctx.arm == "left" else ""
    seen = set()
    targets = [(frame.id, name_of(frame.id), expected_mass(frame.id, ctx.arm)) for frame in FRAMES]
    if wrist is not None:
        targets = [(label, body, _of(wrist.ring_inertial) if body == wrist.ring else want)
                   for label, body, want in targets]  # fmt: skip
        targets.append(("13, its share on the wrist body", wrist.name, _of(wrist.inertial)))
    for label, body, expected in targets:
        seen.add(body)
        frame_id = label.split(",")[0]
        element = f"body {body} (frame {label})"
        if body not in bodies:
            if frame_id != "0" and not expected.massless:
                failures.append(
                    Failure(
                        file,
                        element,
                        f"{file}: no body {body!r} for frame "
                        f"{label}, which has mass {expected.mass} kg",
                    )
                )
            continue
        found = bodies[body] or MASSLESS
        if stand_ins and expected.massless and is_stand_in(found):
            found = MASSLESS
        rows = compare(found, expected)
        key = frame_key(frame_id) if body != getattr(wrist, "name", None) else body
        details[key] = {"body": body, "worst": max(r[3] for r in rows)}
        for quantity, value, want, rel in rows:
            worst = max(worst, rel)
            if rel > tolerances.MASS_RELATIVE:
                failures.append(Failure(
                    file, element,
                    f"{file}: {element}: {quantity} = {value!r}; expected {want!r}{mirrored} "
                    "(Section 4, the inertia converted to the COM: docs/errata.md item 18)",
                ))  # fmt: skip
    for body, data in sorted(bodies.items()):
        stand_in = stand_ins and is_stand_in(data)
        if body not in seen and data is not None and not data.massless and not stand_in:
            failures.append(Failure(
                file, f"body {body}",
                f"{file}: body {body} carries no Table 7 frame but has mass {data.mass!r} kg; "
                "it must be massless" + (" or the stand-in" if stand_ins else ""),
            ))  # fmt: skip
            worst = np.inf
    return CheckResult(
        f"mass properties: {file}", GROUP, worst, tolerances.MASS_RELATIVE, "relative",
        tuple(failures), details,
    )  # fmt: skip


def physical_problems(data: MassData) -> list[str]:
    """What makes a body's mass properties impossible (empty when they are fine)."""
    if data.massless:
        return []
    problems = []
    values = [data.mass, *data.com, *np.ravel(data.inertia)]
    if not np.all(np.isfinite(values)):
        return ["not finite"]
    if not data.mass > 0:
        problems.append(f"mass {data.mass!r} kg is not positive")
    if not np.array_equal(data.inertia, data.inertia.T):
        problems.append("inertia is not symmetric")
    moments = np.linalg.eigvalsh((data.inertia + data.inertia.T) / 2)
    if not moments[0] > 0:
        problems.append(f"inertia is not positive definite (principal moments {moments})")
    slack = tolerances.TRIANGLE_SLACK * np.sum(np.abs(moments))
    if moments[0] + moments[1] < moments[2] - slack:
        problems.append(
            f"principal moments {moments} break the triangle inequality "
            f"({moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g})"
        )
    return problems


def _total_mass(ctx: Context, readings: dict[str, dict]) -> CheckResult:
    """Every file's total mass against the model's (Section 4's masses summed)."""
    expected = ctx.expected.total_mass if ctx.expected is not None else float(
        sum(p.mass for p in MASS_PROPERTIES.values()))
    failures, worst, details = [], 0.0, {}
    for file, bodies in readings.items():
        total = float(sum(d.mass for d in bodies.values() if d is not None))
        error = abs(total - expected)
        details[file] = {"total": total, "model": expected}
        worst = max(worst, error)
        if not error <= tolerances.TOTAL_MASS:
            failures.append(Failure(file, "total mass", f"{file}: total mass {total!r} kg; the "
                                    f"model's is {expected!r} kg ({error:.3e} kg apart)"))
    return CheckResult("total mass vs the model (every file)", GROUP, worst,
                       tolerances.TOTAL_MASS, "kg", tuple(failures), details)  # fmt: skip


def _validity(readings: dict[str, dict]) -> CheckResult:
    failures, checked = [], 0
    for file, bodies in readings.items():
        for body, data in sorted(bodies.items()):
            if data is None:
                continue
            checked += 1
            for problem in physical_problems(data):
                failures.append(Failure(file, f"body {body}", f"{file}: body {body}: {problem}"))
    return count_check(
        "inertia physically valid (every file)", GROUP, "invalid", failures,
        {"bodies_checked": checked},
    )  # fmt: skip


def run(ctx: Context) -> list[CheckResult]:
    frames = ctx.manifest["frames"]

    def urdf_name(label: str) -> str:
        return frames[frame_key(label)]["urdf_link"]

    def osim_name(label: str) -> str:
        return frames[frame_key(label)]["osim_body"]

    def mjcf_name(label: str) -> str:
        entry = frames[frame_key(label)]
        return entry.get("mjcf_body", entry["urdf_link"])

    readers = []
    wrist = ctx.wrist
    for role in ("urdf", "xacro"):
        if role in ctx.trees:
            file = ctx.files[role] + (" (expanded)" if role == "xacro" else "")
            readers.append((file, lambda r=role: read_urdf(ctx.trees[r]), urdf_name, None))
    if "osim" in ctx.trees:
        readers.append((f"{ctx.files['osim']} (XML)", lambda: read_osim_xml(ctx.trees["osim"]),
                        osim_name, wrist))  # fmt: skip
    if "osim/opensim" in ctx.engines:
        engine = ctx.engines["osim/opensim"]
        readers.append((f"{ctx.files['osim']} (OpenSim API)", lambda: read_osim_api(engine),
                        osim_name, wrist))  # fmt: skip
    if "mjcf" in ctx.trees:
        readers.append((ctx.files["mjcf"], lambda: read_mjcf(ctx.trees["mjcf"]), mjcf_name,
                        wrist))  # fmt: skip
    readers.append(("manifest.json", lambda: read_manifest(ctx.manifest), urdf_name, None))
    results, readings = [], {}
    for file, read, name_of, split in readers:
        try:
            bodies = read()
        except Exception as exc:  # noqa: BLE001 - an unreadable inertial fails the file
            failure = Failure(file, "inertial", f"{file}: cannot read the mass properties: "
                              f"{first_line(exc)}")  # fmt: skip
            results.append(
                CheckResult(
                    f"mass properties: {file}",
                    GROUP,
                    np.inf,
                    tolerances.MASS_RELATIVE,
                    "relative",
                    (failure,),
                )
            )
            continue
        readings[file] = bodies
        results.append(_check_source(ctx, file, bodies, name_of, split))
    results.append(_total_mass(ctx, readings))
    results.append(_validity(readings))
    return results


__all__ = ["MassData", "compare", "expected_mass", "physical_problems", "read_osim_api",
           "read_osim_xml", "read_urdf", "run"]  # fmt: skip
