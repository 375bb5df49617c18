"""Shared by the command tests: the embedded arm coupled on both sides, once per session
(the coupling's tests and the Moco assistance study's)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def coupled_embedded(tmp_path_factory):
    """side -> CoupleResult of the embedded arm."""
    from meii_model.commands.coupling.couple import couple

    root = tmp_path_factory.mktemp("embedded")
    return {side: couple(None, side, out=root / side) for side in ("right", "left")}
