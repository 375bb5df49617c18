"""Subject-specific settings: the passive joints and the neutral pose, from a TOML file.

Keys carry their unit (``_deg`` or ``_m``); inside the library everything is SI (rad, m).
Every key is checked against :data:`SCHEMA`: unknown keys, wrong types, NaN or infinite values
and values outside the physical range are rejected with the key, the value and the range.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from meii_model.errors import InputError, cut, printable, shown
from meii_model.files.reading import LIMITS, TOML_DEPTH, read_toml
from meii_model.params import DEFAULT, Params


@dataclass(frozen=True)
class Range:
    """Allowed interval of one setting, in the unit of its key."""

    lower: float
    upper: float
    unit: str  # "deg" or "m"

    def to_si(self, value: float) -> float:
        return math.radians(value) if self.unit == "deg" else value  # m and kg are SI


@dataclass(frozen=True)
class SubjectSettings:
    """Passive coordinates (q1-q5, q7, q18) and the neutral pose, in SI units (rad, m)."""

    cart_rotation: float = 0.0  # q1
    cart_x: float = 0.0  # q2
    cart_z: float = 0.0  # q3
    slide_height: float = 0.0  # q4
    shoulder_abduction: float = 0.0  # q5
    counterweight: float = 0.0  # q7
    handle_position: float = 0.0  # q18
    # The neutral pose: elbow (q6), forearm (q8), and the wrist (alpha, beta, xc).
    elbow_flexion: float = 0.0
    forearm_pronation: float = 0.0
    wrist_flexion: float = 0.0  # alpha
    wrist_deviation: float = 0.0  # beta
    xc: float | None = None  # None: the ring position with all rails at 0.12 m (neutral)

    def as_dict(self) -> dict[str, float | None]:
        return asdict(self)


#: TOML table -> key -> (field of SubjectSettings, allowed range in the key's unit).
#: The passive ranges are this project's choice (docs/conventions.md): the paper and the
#: lab's code give none. The elbow and forearm ranges are the hardware limits.
SCHEMA: dict[str, dict[str, tuple[str, Range]]] = {
    "passive": {
        "cart_rotation_deg": ("cart_rotation", Range(-180.0, 180.0, "deg")),
        "cart_x_m": ("cart_x", Range(-2.0, 2.0, "m")),
        "cart_z_m": ("cart_z", Range(-2.0, 2.0, "m")),
        "slide_height_m": ("slide_height", Range(0.0, 0.6, "m")),
        "shoulder_abduction_deg": ("shoulder_abduction", Range(-90.0, 90.0, "deg")),
        "counterweight_m": ("counterweight", Range(0.0, 0.15, "m")),
        "handle_position_m": ("handle_position", Range(-0.05, 0.05, "m")),
    },
    "neutral": {
        "elbow_flexion_deg": ("elbow_flexion", Range(-91.5, 3.0, "deg")),
        "forearm_pronation_deg": ("forearm_pronation", Range(-99.0, 108.0, "deg")),
        "wrist_flexion_deg": ("wrist_flexion", Range(-32.5, 32.5, "deg")),
        "wrist_deviation_deg": ("wrist_deviation", Range(-31.5, 31.5, "deg")),
        "xc_m": ("xc", Range(0.0, 0.13, "m")),
    },
}

#: The subject's body, for the embedded arm of ``meii-model couple``
#: (meii_model.commands.coupling.arm):
#: segment lengths scale with the height, masses with the body mass. Not part of the robot's
#: settings (no robot file depends on them), but accepted by ``build --config`` so that the
#: subject file ``couple`` writes is one file. Ranges: adults, with room for unit slips to fail.
BODY_SCHEMA: dict[str, dict[str, tuple[str, Range]]] = {
    "body": {
        "height_m": ("height", Range(1.2, 2.3, "m")),
        "mass_kg": ("mass", Range(30.0, 200.0, "kg")),
    },
}


@dataclass(frozen=True)
class BodySize:
    """Stature (m) and body mass (kg); the defaults are de Leva's (1996) male reference."""

    height: float = 1.741
    mass: float = 73.0


#: The allowed range of every SubjectSettings field, in SI units.
FIELD_RANGES: dict[str, tuple[float, float]] = {
    field: (rng.to_si(rng.lower), rng.to_si(rng.upper))
    for table in SCHEMA.values()
    for field, rng in table.values()
}


def _check_value(where: str, value, rng: Range) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where} = {shown(value)}: expected a number in {_span(rng)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond any float
        raise InputError(f"{where} = {shown(value)}: outside the allowed range "
                         f"{_span(rng)}") from None  # fmt: skip
    if not math.isfinite(value):
        raise InputError(f"{where} = {value}: must be finite, in {_span(rng)}")
    if not rng.lower <= value <= rng.upper:
        raise InputError(f"{where} = {_num(value)}: outside the allowed range {_span(rng)}")
    return value


def _num(value: float) -> str:
    """The shortest text that reads back as ``value`` (2.0000001 must not print as 2)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _span(rng: Range) -> str:
    return f"{_num(rng.lower)} .. {_num(rng.upper)} {rng.unit}"


def settings_from_mapping(data: dict, source: str = "subject") -> SubjectSettings:
    """Check a parsed TOML document against :data:`SCHEMA` and convert it to SI."""
    values: dict[str, float] = {}
    body_size_from_mapping(data, source)  # [body] is checked here, used by couple only
    for table, content in data.items():
        if table in BODY_SCHEMA:
            continue
        if table not in SCHEMA:
            allowed = ", ".join(sorted([*SCHEMA, *BODY_SCHEMA]))
            if not isinstance(content, dict):  # a key written above every table header
                homes = [t for t, keys in (*SCHEMA.items(), *BODY_SCHEMA.items()) if table in keys]
                where = f"put it under [{homes[0]}]" if homes else f"tables: {allowed}"
                raise InputError(f"{source}: key {printable(table)} = {shown(content)} is "
                                 f"outside any table; {where}")  # fmt: skip
            raise InputError(f"{source}: unknown table [{cut(table)}]; allowed: "
                             f"{allowed}")  # fmt: skip
        if not isinstance(content, dict):
            raise InputError(f"{source}: '{table}' must be a table [{table}]")
        for key, value in content.items():
            if key not in SCHEMA[table]:
                allowed = ", ".join(sorted(SCHEMA[table]))
                raise InputError(f"{source}: unknown key {table}.{cut(key)}; allowed: "
                                 f"{allowed}")  # fmt: skip
            field, rng = SCHEMA[table][key]
            values[field] = rng.to_si(_check_value(f"{source}: {table}.{key}", value, rng))
    settings = SubjectSettings(**values)
    check_neutral_reachable(settings, source)
    return settings


def body_size_from_mapping(data: dict, source: str = "subject") -> BodySize:
    """The ``[body]`` table of a parsed subject file (absent keys: :class:`BodySize`'s)."""
    content = data.get("body", {})
    if not isinstance(content, dict):
        raise InputError(f"{source}: 'body' must be a table [body]")
    values: dict[str, float] = {}
    for key, value in content.items():
        if key not in BODY_SCHEMA["body"]:
            allowed = ", ".join(sorted(BODY_SCHEMA["body"]))
            raise InputError(f"{source}: unknown key body.{cut(key)}; allowed: "
                             f"{allowed}")  # fmt: skip
        field, rng = BODY_SCHEMA["body"][key]
        values[field] = rng.to_si(_check_value(f"{source}: body.{key}", value, rng))
    return BodySize(**values)


def load_subject_file(path: str | Path | None) -> tuple[SubjectSettings, BodySize]:
    """The robot's settings and the subject's body size from one TOML file (``-``: standard
    input; read as :func:`load_subject` reads it)."""
    if path is None:
        return SubjectSettings(), BodySize()
    path = Path(path)
    data = _read_toml(path)
    return settings_from_mapping(data, source=str(path)), body_size_from_mapping(data, str(path))


def _read_toml(path: Path) -> dict:
    return read_toml(path, f"--config {path}", "subject file")


def check_neutral_reachable(
    settings: SubjectSettings, source: str = "subject", params: Params = DEFAULT
) -> None:
    """Reject a neutral wrist pose that the RPS mechanism cannot reach within rail travel."""
    from meii_model.kinematics.rps import Status, rail_limits_text, solve_rps

    pose = [settings.wrist_flexion, settings.wrist_deviation, neutral_xc(settings, params)]
    sol = solve_rps([pose], params=params)
    status = Status(int(sol.status[0]))
    if status != Status.OK:
        detail = f" ({rail_limits_text(sol.q[0])})" if status == Status.RAIL_OUT_OF_TRAVEL else ""
        raise InputError(
            f"{source}: neutral pose wrist_flexion_deg = {math.degrees(pose[0]):.10g}, "
            f"wrist_deviation_deg = {math.degrees(pose[1]):.10g}, xc_m = {_num(pose[2])}: "
            f"{status.reason}{detail}"
        )


def neutral_xc(settings: SubjectSettings, params: Params = DEFAULT) -> float:
    """xc of the neutral pose: the setting, or the level wrist with all rails at 0.12 m."""
    if settings.xc is not None:
        return settings.xc
    from meii_model.kinematics.rps import neutral_pose

    return float(neutral_pose(params)[9])


def load_subject(path: str | Path | None) -> SubjectSettings:
    """Settings from a TOML file (``-``: standard input), or the defaults when ``path`` is
    None. The file is read by :func:`meii_model.files.reading.read_toml`: a regular file of at
    most :data:`CONFIG_LIMIT` bytes, UTF-8 (a byte-order mark is dropped), nested at most
    :data:`CONFIG_DEPTH` deep, no number of more than 40 digits."""
    if path is None:
        return SubjectSettings()
    return settings_from_mapping(_read_toml(Path(path)), source=str(path))


#: A subject file is a few hundred bytes; this is far beyond any.
CONFIG_LIMIT = LIMITS["subject file"]
#: Deepest nesting of tables, arrays and dotted keys a subject file may hold (it needs 2).
CONFIG_DEPTH = TOML_DEPTH


def settings_fields() -> tuple[str, ...]:
    return tuple(f.name for f in fields(SubjectSettings))
