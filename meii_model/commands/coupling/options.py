"""The coupling's own settings: names in a human model, the grip, the cuffs' bushings.

Read from the TOML file given to ``meii-model couple --coupling FILE`` (every key optional):

```toml
[coordinates]            # names in a model the tool does not recognise
elbow = "elbow_flexion"
pro_sup = "pro_sup"
wrist_flexion = "flexion"
wrist_deviation = "deviation"

[reference]              # the reference pose: coordinate = value (deg, or m if it translates)
arm_add_r = -30.0

[grip]
body = "hand_r"                    # default: the body the wrist's coordinates move
point_m = [0.0, -0.068, 0.0]       # in that body; default: its centre of mass

[cuffs.upper_arm]                  # also [cuffs.forearm], [cuffs.handle]
position = 0.5                     # along the segment, 0 proximal joint .. 1 distal joint
translational_stiffness_n_per_m = 2000.0
rotational_stiffness_nm_per_rad = 20.0
translational_damping_ns_per_m = 40.0
rotational_damping_nms_per_rad = 0.4
```
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from meii_model.errors import InputError, cut, shown
from meii_model.files.reading import read_toml

ROLES = ("elbow", "pro_sup", "wrist_flexion", "wrist_deviation")
CUFFS = ("upper_arm", "forearm", "handle")
TABLES = ("coordinates", "reference", "grip", "cuffs")


@dataclass(frozen=True)
class Cuff:
    """One strap between the exo and the arm: a BushingForce (OpenSim), same values on its
    three axes. ``position``: where along the human segment (0 proximal .. 1 distal joint);
    the handle sits at the grip point and ignores it."""

    position: float
    translational_stiffness: float  # N/m
    rotational_stiffness: float  # N m/rad
    translational_damping: float  # N s/m
    rotational_damping: float  # N m s/rad


#: Soft straps over soft tissue: 2 kN/m and 20 N m/rad are of the order measured for
#: strapped orthosis cuffs (docs/coupling.md); the damping gives the arm's segments a few
#: milliseconds of relaxation time at these stiffnesses.
DEFAULT_CUFF = Cuff(0.5, 2000.0, 20.0, 40.0, 0.4)
CUFF_KEYS = {
    "position": ("position", 0.0, 1.0),
    "translational_stiffness_n_per_m": ("translational_stiffness", 1.0, 1e6),
    "rotational_stiffness_nm_per_rad": ("rotational_stiffness", 0.01, 1e4),
    "translational_damping_ns_per_m": ("translational_damping", 0.0, 1e4),
    "rotational_damping_nms_per_rad": ("rotational_damping", 0.0, 1e3),
}


@dataclass(frozen=True)
class CouplingOptions:
    coordinates: dict[str, str] | None = None  # role -> coordinate name; None: recognise
    reference: dict[str, float] = field(default_factory=dict)  # coordinate -> deg or m
    grip_body: str | None = None
    grip_point: tuple[float, float, float] | None = None
    cuffs: dict[str, Cuff] = field(default_factory=lambda: dict.fromkeys(CUFFS, DEFAULT_CUFF))


def _number(where: str, value, lower: float, upper: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or (
            isinstance(value, float) and not math.isfinite(value)):  # fmt: skip
        raise InputError(f"{where} = {shown(value)}: expected a number in {lower:g} .. "
                         f"{upper:g}")  # fmt: skip
    if not lower <= value <= upper:  # exact for an integer of any size
        raise InputError(f"{where} = {shown(value)}: outside the allowed range {lower:g} .. "
                         f"{upper:g}")  # fmt: skip
    return float(value)


def options_from_mapping(data: dict, source: str) -> CouplingOptions:
    """Check a parsed coupling file; unknown tables and keys are refused by name."""
    options = CouplingOptions()
    for table, content in data.items():
        if table not in TABLES or not isinstance(content, dict):
            raise InputError(f"{source}: unknown table [{cut(table)}]; allowed: "
                             f"{', '.join(TABLES)}")  # fmt: skip
        if table == "reference":
            values = {k: _number(f"{source}: reference.{cut(k)}", v, -360.0, 360.0)
                      for k, v in content.items()}  # fmt: skip
            options = replace(options, reference=values)
        elif table == "coordinates":
            unknown = sorted(set(content) - set(ROLES))
            missing = [role for role in ROLES if role not in content]
            if unknown or missing:
                what = f"unknown key coordinates.{cut(unknown[0])}" if unknown else (
                    f"missing key coordinates.{missing[0]}")
                raise InputError(f"{source}: {what}; [coordinates] needs {', '.join(ROLES)}")
            for role, name in content.items():
                if not isinstance(name, str) or not name or len(name) > 200:
                    raise InputError(f"{source}: coordinates.{role} = {shown(name)}: expected "
                                     "a name")  # fmt: skip
            options = replace(options, coordinates=dict(content))
        elif table == "grip":
            for key, value in content.items():
                if key == "body" and isinstance(value, str) and value and len(value) <= 200:
                    options = replace(options, grip_body=value)
                elif key == "point_m" and isinstance(value, list) and len(value) == 3:
                    point = tuple(_number(f"{source}: grip.point_m", v, -1.0, 1.0) for v in value)
                    options = replace(options, grip_point=point)
                else:
                    raise InputError(
                        f"{source}: grip.{cut(key)} = {shown(value)}: allowed keys body "
                        "(a name), point_m (three numbers, m)"
                    )
        else:
            cuffs = dict(options.cuffs)
            for name, values in content.items():
                if name not in CUFFS or not isinstance(values, dict):
                    raise InputError(f"{source}: unknown cuff [cuffs.{cut(name)}]; "
                                     f"allowed: {', '.join(CUFFS)}")  # fmt: skip
                cuff = cuffs[name]
                for key, value in values.items():
                    if key not in CUFF_KEYS:
                        raise InputError(f"{source}: unknown key cuffs.{name}.{cut(key)}; "
                                         "allowed: "
                                         f"{', '.join(CUFF_KEYS)}")  # fmt: skip
                    attr, lower, upper = CUFF_KEYS[key]
                    cuff = replace(cuff, **{attr: _number(
                        f"{source}: cuffs.{name}.{key}", value, lower, upper)})  # fmt: skip
                cuffs[name] = cuff
            options = replace(options, cuffs=cuffs)
    return options


def load_options(path: str | Path | None) -> CouplingOptions:
    """The coupling file (``-``: standard input), read as a subject file is
    (:func:`meii_model.files.reading.read_toml`: a regular file within its limit, UTF-8,
    bounded nesting and digits), then checked (:func:`options_from_mapping`)."""
    if path is None:
        return CouplingOptions()
    data = read_toml(path, f"--coupling {path}", "coupling file")
    return options_from_mapping(data, str(path))
