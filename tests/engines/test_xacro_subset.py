"""The xacro subset a build's xacro may use: everything the writer emits is in it, and any
construct that reaches beyond arithmetic is refused with its line."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines.xacro_subset import check_subset
from meii_model.errors import InputError


@pytest.mark.parametrize(("arm", "options"), [
    ("right", {}), ("left", {"up": "z"}), ("left", {"mesh_uri": "package"}),
])  # fmt: skip
def test_what_the_writer_emits_is_inside_the_subset(arm, options):
    from meii_model.commands.build import arm_options
    from meii_model.robot.model import build_model
    from meii_model.writers import xacro
    from meii_model.writers._format import WriteOptions

    chosen = arm_options(WriteOptions(**options), arm)
    root = etree.fromstring(xacro.to_bytes(build_model(arm), chosen))
    check_subset(root, "meii_exo.urdf.xacro")


HEAD = ('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:arg name="arm" '
        'default="right"/><xacro:property name="s" value="1"/><xacro:property name="w" '
        'value="$(arg arm)"/>\n')  # fmt: skip
OPERANDS = st.sampled_from(["s", "w", "1", "0.5", "-2e-3", "'a'", "float(s)", "str(w)"])
OPERATORS = st.sampled_from([" + ", " - ", " * ", " / ", " <= ", " == ", " in ", " and "])
FORBIDDEN = st.sampled_from([
    ("__import__('os')", "__import__"), ("open('/etc/x')", "open"), ("s.real", "s.real"),
    ("math.pi", "math.pi"), ("s ** 2", "Pow"), ("[s][0]", "subscript"), ("[s]", "list"),
    ("(lambda: 1)()", "lambda"), ("s if s else __builtins__", "__builtins__"),
    ("'x' * 10000000", "10000000"), ("s.__class__", "__class__"), ("len(w)", "len"),
])  # fmt: skip


@st.composite
def expressions(draw, forbidden=None) -> str:
    parts = [draw(OPERANDS)]
    for _ in range(draw(st.integers(0, 4))):
        parts += [draw(OPERATORS), draw(OPERANDS)]
    if forbidden is not None:
        parts.insert(2 * draw(st.integers(0, len(parts) // 2)), f"({forbidden}) + ")
    return "".join(parts)


def _document(expression: str) -> etree._Element:
    text = expression.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;")
    return etree.fromstring(f'{HEAD}<link name="x${{{text}}}"/></robot>')


@settings(max_examples=60, deadline=None)
@given(expressions())
def test_arithmetic_on_properties_is_accepted(expression):
    check_subset(_document(expression), "t.xacro")


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_any_construct_beyond_it_is_refused_with_its_line(data):
    snippet, named = data.draw(FORBIDDEN)
    expression = data.draw(expressions(forbidden=snippet))
    with pytest.raises(InputError, match=r"t\.xacro, line 2: ") as refused:
        check_subset(_document(expression), "t.xacro")
    assert named in str(refused.value), (expression, str(refused.value))
