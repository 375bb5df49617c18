"""Printed numbers: a value that rounds to zero is shown without a minus sign."""

from __future__ import annotations

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from meii_model.commands.number_text import format_number

SPECS = (".4f", ".6f", "+.6f", "+.9f", "+.4f", "+.6e")


@given(value=st.floats(-1e3, 1e3), spec=st.sampled_from(SPECS))
def test_the_text_is_formats_except_a_minus_zero(value, spec):
    text = format_number(value, spec)
    assert float(text) == float(format(value, spec))  # the same number, to the digit
    if float(text) == 0.0:
        assert not text.startswith("-"), text
    else:
        assert text == format(value, spec)


@pytest.mark.parametrize("value, spec, text", [
    (-1e-9, ".4f", "0.0000"), (-0.0, "+.6e", "+0.000000e+00"), (-4e-5, "+.4f", "+0.0000"),
    (-5e-5, ".4f", "-0.0001"), (-0.00004999, ".4f", "0.0000"),
])  # fmt: skip
def test_values_at_the_edge_of_the_last_digit(value, spec, text):
    assert format_number(value, spec) == text


def test_the_commands_print_no_minus_zero():
    from click.testing import CliRunner

    from meii_model_cli.main import cli

    solved = CliRunner().invoke(cli, ["solve", "--alpha", "0", "--beta", "0", "--xc", "0.1"])
    assert solved.exit_code == 0, solved.output
    assert re.search(r"gamma +\+0\.000000000 rad +\(\+0\.000000 deg\)", solved.output)
    assert not re.search(r"-0\.0+\b(?!\d)", solved.output), solved.output
