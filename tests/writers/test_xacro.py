"""The xacro template expands to the URDF of the same model, for both arms and any subject."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines import xacro_engine
from meii_model.errors import InputError
from meii_model.kinematics.serial import PASSIVE
from meii_model.robot.model import ARMS, build_model
from meii_model.robot.subject import FIELD_RANGES, SubjectSettings
from meii_model.writers import WriteOptions, urdf
from meii_model.writers import xacro as xacro_writer
from meii_model.writers._format import ZERO_SNAP

X = f"{{{xacro_writer.XACRO_NS}}}"
DEFAULT_RIGHT = build_model("right")
PASSIVE_NAMES = [c.name for c in DEFAULT_RIGHT.coordinates if c.role == PASSIVE]
PASSIVE_SETTINGS = st.fixed_dictionaries(
    {name: st.floats(*FIELD_RANGES[name], allow_nan=False) for name in PASSIVE_NAMES}
)
MESH_OPTIONS = st.sampled_from(
    [WriteOptions(), WriteOptions(mesh_uri="package"), WriteOptions("package", "my_exo_pkg"),
     WriteOptions(up="z"), WriteOptions("package", "my_exo_pkg", up="z")]
)


def _numbers(text: str) -> np.ndarray | None:
    try:
        return np.array(text.split(), dtype=float)
    except ValueError:
        return None


def robot_differences(a: bytes, b: bytes, tol: float = 1e-12) -> list[str]:
    """Where two URDFs differ: top-level elements by (tag, name), then element by element;
    names and strings exactly, numbers to ``tol``. Comments and element order are ignored."""
    ra, rb = etree.fromstring(a), etree.fromstring(b)
    out = [] if ra.get("name") == rb.get("name") else [f"robot name {ra.get('name')}"]

    def keyed(root):
        elements = [el for el in root if isinstance(el.tag, str)]
        table = {(el.tag, el.get("name")): el for el in elements}
        assert len(table) == len(elements), "duplicate top-level elements"
        return table

    ka, kb = keyed(ra), keyed(rb)
    out += [f"only in one: {k}" for k in sorted(set(ka) ^ set(kb), key=str)]
    for key in sorted(set(ka) & set(kb), key=str):
        ea = [el for el in ka[key].iter() if isinstance(el.tag, str)]
        eb = [el for el in kb[key].iter() if isinstance(el.tag, str)]
        if [e.tag for e in ea] != [e.tag for e in eb]:
            out.append(f"{key}: elements {[e.tag for e in ea]} != {[e.tag for e in eb]}")
            continue
        for x, y in zip(ea, eb, strict=True):
            if set(x.attrib) != set(y.attrib):
                out.append(f"{key} <{x.tag}>: attributes {sorted(x.attrib)} != {sorted(y.attrib)}")
                continue
            for attr, u in x.attrib.items():
                v = y.get(attr)
                nu, nv = _numbers(u), _numbers(v)
                if nu is None or nv is None or nu.shape != nv.shape:
                    if u != v:
                        out.append(f"{key} <{x.tag} {attr}>: {u!r} != {v!r}")
                elif not np.all(np.abs(nu - nv) <= tol):
                    out.append(f"{key} <{x.tag} {attr}>: {u} != {v}")
    return out


def test_the_committed_template_is_a_fresh_generation():
    assert xacro_writer.TEMPLATE.read_bytes() == xacro_writer.template_bytes(), (
        "templates/meii_exo.urdf.xacro is stale: run python -m meii_model.writers.xacro"
    )


@pytest.mark.parametrize("arm", ARMS)
def test_expanding_the_template_gives_the_urdf_of_the_arm(arm):
    args = {} if arm == "right" else {"arm": "left"}  # the default expansion is the right arm
    expanded = xacro_engine.expand(xacro_writer.TEMPLATE, args)
    assert robot_differences(expanded, urdf.to_bytes(build_model(arm))) == []


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(arm=st.sampled_from(ARMS), values=PASSIVE_SETTINGS, options=MESH_OPTIONS)
def test_expansion_with_a_models_arguments_is_that_models_urdf(arm, values, options):
    model = build_model(arm, SubjectSettings(**values))
    expanded = xacro_engine.expand(xacro_writer.TEMPLATE, xacro_writer.xacro_args(model, options))
    assert robot_differences(expanded, urdf.to_bytes(model, options)) == []


@settings(max_examples=6, deadline=None)
@given(arm=st.sampled_from(ARMS), values=PASSIVE_SETTINGS, options=MESH_OPTIONS)
def test_a_template_written_from_a_model_defaults_to_that_model(
    tmp_path_factory, arm, values, options
):
    model = build_model(arm, SubjectSettings(**values))
    path = xacro_writer.write(model, tmp_path_factory.mktemp("xacro"), options)[0]
    args = xacro_writer.xacro_args(model, options)
    assert xacro_engine.declared_args(path) == args
    assert args["arm"] == arm
    assert options.mesh_path("base.stl") == args["mesh_prefix"] + "/base.stl"
    for name in PASSIVE_NAMES:  # exact, round-off below ZERO_SNAP written as 0
        assert float(args[name]) == (values[name] if abs(values[name]) >= ZERO_SNAP else 0.0)
    assert robot_differences(xacro_engine.expand(path), urdf.to_bytes(model, options)) == []


def test_a_single_changed_number_is_caught():
    expanded = xacro_engine.expand(xacro_writer.TEMPLATE)
    root = etree.fromstring(expanded)
    origin = root.find("joint[@name='slider3_rotation']/origin")
    xyz = np.array(origin.get("xyz").split(), float) + [0.0, 0.0, 1e-11]
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    differences = robot_differences(etree.tostring(root), urdf.to_bytes(DEFAULT_RIGHT))
    assert len(differences) == 1 and "slider3_rotation" in differences[0]


def test_one_macro_for_the_three_slider_rail_units():
    root = etree.fromstring(xacro_writer.TEMPLATE.read_bytes())
    macros = root.findall(f"{X}macro")
    assert [m.get("name") for m in macros] == [xacro_writer.UNIT_MACRO]
    # each rail's share of the wrist friction is an argument (physics.urdf_dynamics)
    assert macros[0].get("params") == "index xyz rpy damping friction"
    calls = root.findall(f"{X}{xacro_writer.UNIT_MACRO}")
    assert [c.get("index") for c in calls] == ["1", "2", "3"]
    # The units are not written out a second time.
    top_level = {el.get("name") for el in root if el.tag in ("link", "joint")}
    for i in (1, 2, 3):
        assert not {f"slider{i}", f"rail{i}", f"slider{i}_rotation"} & top_level
    names = {el.get("name") for el in macros[0].iter("link", "joint")}
    assert names == {"slider${index}", "rail${index}", "slider${index}_rotation",
                     "rail${index}_translation"}  # fmt: skip
    properties = {p.get("name") for p in root.findall(f"{X}property")}
    assert {"slider_mass", "slider_com", "rail_mass", "rail_ixz"} <= properties


def test_arguments_and_their_defaults():
    assert xacro_engine.declared_args(xacro_writer.TEMPLATE) == {
        "arm": "right", "mesh_prefix": "meshes", "up": "y",
        **{name: "0" for name in PASSIVE_NAMES}
    }  # fmt: skip


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ({"arm": "middle"}, "arm:=middle: allowed values are right or left"),
        ({"up": "x"}, "up:=x: allowed values are y or z"),
        ({"cart_x": 2.5}, "cart_x:=2.5: outside the allowed range -2 .. 2 m"),
        ({"counterweight": -0.01}, "counterweight:=-0.01: outside the allowed range 0 .. 0.15 m"),
        ({"shoulder_abduction": "wide"}, "could not convert string to float: 'wide'"),
        ({"elbow": 0.1}, "xacro arg 'elbow' = 0.1: not an argument of meii_exo.urdf.xacro"),
    ],
)
def test_bad_arguments_are_input_errors(args, message):
    with pytest.raises(InputError, match=re.escape(message)) as info:
        xacro_engine.expand(xacro_writer.TEMPLATE, args)
    assert "\n" not in str(info.value)


def test_the_left_arm_template_differs_only_in_its_default_arm():
    right = xacro_writer.to_bytes(DEFAULT_RIGHT)
    left = xacro_writer.to_bytes(build_model("left"))
    assert left == right.replace(b'name="arm" default="right"', b'name="arm" default="left"')


def test_the_signs_come_from_the_two_arms_numbers():
    """``s`` goes where the left arm's number is the right's negative, nowhere else; a number
    the mirror maps to anything else stops the writer."""
    assert xacro_writer.signed("0.25", "0.25") == "0.25"
    assert xacro_writer.signed("0.25", "-0.25") == "${0.25*s}"
    assert xacro_writer.signed("1", "-1") == "${s}" and xacro_writer.signed("-1", "1") == "${-s}"
    with pytest.raises(ValueError, match="neither the same nor its negative"):
        xacro_writer.signed("0.25", "0.5")


@pytest.mark.parametrize("arm", ARMS)
def test_up_z_expands_to_the_z_up_urdf(arm):
    model = build_model(arm)
    options = WriteOptions(up="z")
    expanded = xacro_engine.expand(xacro_writer.TEMPLATE, xacro_writer.xacro_args(model, options))
    assert robot_differences(expanded, urdf.to_bytes(model, options)) == []
    assert b"world_y_up" in expanded
    assert b"world_y_up" not in xacro_engine.expand(xacro_writer.TEMPLATE, {"arm": arm})
