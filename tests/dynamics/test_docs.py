"""docs/dynamics.md's tables are what the code gives, and its claims about
InverseDynamicsTool hold."""

from __future__ import annotations

import re

from click.testing import CliRunner

from meii_model.commands.inverse_dynamics import force_column
from meii_model.dynamics import ACTUATED_COORDINATES
from meii_model.dynamics.tables import effective_inertia_table
from meii_model.engines.opensim_analysis import (
    inverse_dynamics_tool_rows,
    inverse_dynamics_tool_table,
)
from meii_model_cli.main import cli
from tests.conftest import REPO

DOC = REPO / "docs" / "dynamics.md"
TRIAL = REPO / "examples" / "trial_encoders.csv"


def block(name: str) -> str:
    match = re.search(rf"<!-- {name} -->\n(.*?)\n<!-- end -->", DOC.read_text(), re.S)
    assert match, name
    return match.group(1)


def test_effective_inertia_table_is_the_models(models):
    assert block("effective-inertia-table") == effective_inertia_table(models["right"]), (
        "regenerate it: python -m meii_model.dynamics.tables")


def test_inverse_dynamics_tool_ignores_the_loops(build_dir, tmp_path):
    motion, ours = tmp_path / "trial.mot", tmp_path / "ours.sto"
    runner = CliRunner()
    for args in (["motion", TRIAL, "--model", build_dir, "-o", motion],
                 ["dynamics", TRIAL, "--model", build_dir, "-o", ours]):
        result = runner.invoke(cli, [str(a) for a in args])
        assert result.exit_code == 0, result.output
    rows = inverse_dynamics_tool_rows(build_dir, motion, ours)
    assert block("inverse-dynamics-tool-table") == inverse_dynamics_tool_table(rows)
    actuated = {force_column(name) for name in ACTUATED_COORDINATES}
    for label, tool, mine in rows:
        if label not in actuated:
            assert mine == 0.0
        if label.startswith(("slider", "bearing")):
            assert abs(tool) > 1e-3, label  # a moment nothing can apply
    rails = [(tool, mine) for label, tool, mine in rows if label.startswith("rail")]
    assert max(abs(tool - mine) for tool, mine in rails) > 0.5  # N
