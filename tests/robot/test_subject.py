"""Subject settings (meii_model/robot/subject.py, examples/subject.toml): every key checked.

Unknown keys, wrong types, NaN or infinite values, values out of range and a neutral wrist pose
the mechanism cannot reach are each rejected with an InputError naming the key, the value and
what is allowed; values in range are converted to SI exactly and reach the model. The CLI side
(exit code 2, no output folder) is in tests/cli/test_build_cli.py.
"""

from __future__ import annotations

import datetime
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError
from meii_model.kinematics.rps import Status, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES, PASSIVE
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import ACTUATED, ANATOMICAL
from meii_model.robot.model import build_model
from meii_model.robot.subject import (
    FIELD_RANGES,
    SCHEMA,
    SubjectSettings,
    load_subject,
    neutral_xc,
    settings_from_mapping,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "subject.toml"
KEYS = [(table, key) for table, keys in SCHEMA.items() for key in keys]
WRIST_KEYS = {("neutral", "wrist_flexion_deg"), ("neutral", "wrist_deviation_deg"),
              ("neutral", "xc_m")}  # fmt: skip
FAST = settings(max_examples=30, deadline=None)


def _rejected(data: dict) -> str:
    with pytest.raises(InputError) as info:
        settings_from_mapping(data, source="subject.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("subject.toml: ")
    return message


def _num(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _span(table: str, key: str) -> str:
    rng = SCHEMA[table][key][1]
    return f"{_num(rng.lower)} .. {_num(rng.upper)} {rng.unit}"


# --------------------------------------------------------------------------------------
# The example file and the ranges.


def test_example_file_is_a_real_subject_and_documents_every_key():
    text = EXAMPLE.read_text(encoding="utf-8")
    example, default = load_subject(EXAMPLE).as_dict(), SubjectSettings().as_dict()
    changed = {key for key in example if example[key] != default[key]}
    # A subject, not the defaults: the passive set-up and the resting elbow differ.
    assert {"slide_height", "shoulder_abduction", "counterweight", "handle_position",
            "elbow_flexion"} <= changed  # fmt: skip
    for table, key in KEYS:
        assert key in text, f"examples/subject.toml does not mention {table}.{key}"
        rng = SCHEMA[table][key][1]
        line = next(line for line in text.splitlines() if key in line)
        assert f"{_num(rng.lower)} .. {_num(rng.upper)} {rng.unit}" in line, line
    assert set(tomllib.loads(text)) == set(SCHEMA)


def test_passive_schema_covers_every_passive_coordinate():
    passive = {c.name for c in COORDINATES if c.role == PASSIVE}
    fields = {field for field, _ in SCHEMA["passive"].values()}
    assert fields == passive


def test_elbow_and_forearm_ranges_are_the_hardware_limits():
    for name in ("elbow_flexion", "forearm_pronation"):
        lo, hi = FIELD_RANGES[name]
        assert math.isclose(lo, ACTUATED[name].lower, rel_tol=1e-15)
        assert math.isclose(hi, ACTUATED[name].upper, rel_tol=1e-15)


def test_wrist_ranges_are_half_the_table_1_range_of_motion():
    """Table 1: W-Flx/Ext ROM 65 deg, W-Rad/Uln 63 deg, centred on the neutral wrist."""
    for key, joint in (("wrist_flexion_deg", "wrist_flexion"),
                       ("wrist_deviation_deg", "wrist_deviation")):  # fmt: skip
        rng = SCHEMA["neutral"][key][1]
        assert rng.unit == "deg"
        assert (rng.lower, rng.upper) == (-ANATOMICAL[joint].rom_deg / 2,
                                          ANATOMICAL[joint].rom_deg / 2)  # fmt: skip
    assert (SCHEMA["neutral"]["wrist_flexion_deg"][1].upper,
            SCHEMA["neutral"]["wrist_deviation_deg"][1].upper) == (32.5, 31.5)  # fmt: skip


def test_every_key_names_its_unit():
    for table, key in KEYS:
        unit = SCHEMA[table][key][1].unit
        assert key.endswith(f"_{unit}"), (table, key)


# --------------------------------------------------------------------------------------
# Accepted values.


@FAST
@given(st.sampled_from([k for k in KEYS if k not in WRIST_KEYS]), st.data())
def test_values_in_range_are_accepted_and_converted_to_si(table_key, data):
    table, key = table_key
    field, rng = SCHEMA[table][key]
    value = data.draw(st.floats(rng.lower, rng.upper, allow_nan=False))
    result = settings_from_mapping({table: {key: value}})
    expected = math.radians(value) if rng.unit == "deg" else value
    assert getattr(result, field) == expected


def test_integers_are_accepted():
    result = settings_from_mapping({"neutral": {"elbow_flexion_deg": -45}})
    assert result.elbow_flexion == math.radians(-45.0)


@FAST
@given(st.floats(-32.5, 32.5), st.floats(-31.5, 31.5), st.floats(0.0, 0.13))
def test_a_neutral_wrist_is_accepted_exactly_when_the_mechanism_reaches_it(alpha, beta, xc):
    data = {"neutral": {"wrist_flexion_deg": alpha, "wrist_deviation_deg": beta, "xc_m": xc}}
    status = Status(int(solve_rps([[math.radians(alpha), math.radians(beta), xc]]).status[0]))
    if status == Status.OK:
        result = settings_from_mapping(data)
        assert (result.wrist_flexion, result.wrist_deviation, result.xc) == (
            math.radians(alpha), math.radians(beta), xc)  # fmt: skip
    else:
        message = _rejected(data)
        assert "neutral pose" in message and "xc_m" in message and status.reason in message


def test_default_xc_is_the_neutral_rails():
    """No xc: the level wrist with all three rails at 0.12 m (hardware facts)."""
    model = build_model("right")
    rails = model.default_q[11:14]
    np.testing.assert_allclose(rails, 0.12, atol=1e-12)
    # hardware facts: at alpha = beta = 0 the rails are l = sqrt(xc^2 + d^2), d = 0.0516152 m.
    level_xc = math.sqrt(0.12**2 - 0.0516152**2)
    assert neutral_xc(SubjectSettings()) == pytest.approx(level_xc, abs=1e-7)


@settings(max_examples=10, deadline=None)
@given(
    st.floats(-180, 180), st.floats(0.0, 0.6), st.floats(0.0, 0.15),
    st.floats(-91.5, 3.0), st.floats(-99.0, 108.0), st.floats(-20.0, 20.0), st.floats(-20.0, 20.0),
)  # fmt: skip
def test_settings_reach_the_model_defaults(rot, height, weight, elbow, forearm, alpha, beta):
    settings_ = settings_from_mapping({
        "passive": {"cart_rotation_deg": rot, "slide_height_m": height, "counterweight_m": weight},
        "neutral": {"elbow_flexion_deg": elbow, "forearm_pronation_deg": forearm,
                    "wrist_flexion_deg": alpha, "wrist_deviation_deg": beta, "xc_m": 0.095},
    })  # fmt: skip
    for arm in ("right", "left"):
        q = build_model(arm, settings_).default_q
        assert q[COORDINATE_INDEX["cart_rotation"]] == math.radians(rot)
        assert q[COORDINATE_INDEX["slide_height"]] == height
        assert q[COORDINATE_INDEX["counterweight"]] == weight
        assert q[COORDINATE_INDEX["elbow_flexion"]] == math.radians(elbow)
        assert q[COORDINATE_INDEX["forearm_pronation"]] == math.radians(forearm)
        sol = solve_rps([math.radians(alpha), math.radians(beta), 0.095])
        np.testing.assert_allclose(q[8:17], serial_from_rps(sol.q)[0], atol=1e-12)


# --------------------------------------------------------------------------------------
# Rejected values: each names the key, the value and what is allowed.


@FAST
@given(st.sampled_from(KEYS), st.data())
def test_values_out_of_range_are_rejected(table_key, data):
    table, key = table_key
    rng = SCHEMA[table][key][1]
    width = rng.upper - rng.lower
    value = data.draw(st.one_of(
        st.floats(rng.upper, rng.upper + 10 * width, exclude_min=True),
        st.floats(rng.lower - 10 * width, rng.lower, exclude_max=True),
    ))  # fmt: skip
    message = _rejected({table: {key: value}})
    assert f"{table}.{key} = {_num(value)}" in message
    assert _span(table, key) in message


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("table_key", KEYS, ids=[f"{t}.{k}" for t, k in KEYS])
def test_nan_and_infinite_values_are_rejected(table_key, value):
    table, key = table_key
    message = _rejected({table: {key: value}})
    assert f"{table}.{key} = {value}" in message
    assert "finite" in message and _span(table, key) in message


@pytest.mark.parametrize(
    "value",
    ["0.1", True, [0.1], {"value": 0.1}, datetime.date(2020, 1, 1), datetime.time(1, 2)],
    ids=["string", "bool", "array", "table", "date", "time"],
)
def test_wrong_types_are_rejected(value):
    message = _rejected({"passive": {"cart_x_m": value}})
    assert f"passive.cart_x_m = {value!r}" in message
    assert "expected a number" in message and _span("passive", "cart_x_m") in message


def test_unknown_keys_and_tables_are_rejected_with_what_is_allowed():
    message = _rejected({"passive": {"cart_y_m": 0.1}})
    assert "passive.cart_y_m" in message
    for key in SCHEMA["passive"]:
        assert key in message
    message = _rejected({"neutral": {"elbow_flexion": 10.0}})  # the unit suffix is required
    assert "neutral.elbow_flexion" in message and "elbow_flexion_deg" in message
    message = _rejected({"wrist": {"alpha_deg": 10.0}})
    assert "[wrist]" in message and "neutral, passive" in message
    message = _rejected({"passive": 0.1})
    assert "[passive]" in message


def test_an_unreachable_neutral_pose_is_rejected():
    message = _rejected({"neutral": {"xc_m": 0.13, "wrist_flexion_deg": 30.0}})
    assert "wrist_flexion_deg = 30" in message and "xc_m = 0.13" in message
    assert "0.050 .. 0.133 m" in message


# --------------------------------------------------------------------------------------
# Files.


def test_load_subject_reads_toml_and_rejects_bad_files(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("[neutral]\nelbow_flexion_deg = -30\nxc_m = 0.1\n", encoding="utf-8")
    result = load_subject(good)
    assert (result.elbow_flexion, result.xc) == (math.radians(-30.0), 0.1)
    assert load_subject(None) == SubjectSettings()

    with pytest.raises(InputError, match="no such file"):
        load_subject(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[passive\ncart_x_m = 1\n", encoding="utf-8")
    with pytest.raises(InputError, match="not valid TOML"):
        load_subject(broken)
    nan = tmp_path / "nan.toml"
    nan.write_text("[passive]\ncart_x_m = nan\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"nan\.toml: passive\.cart_x_m = nan: must be finite"):
        load_subject(nan)
    inf = tmp_path / "inf.toml"
    inf.write_text("[neutral]\nxc_m = -inf\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"neutral\.xc_m = -inf"):
        load_subject(inf)
