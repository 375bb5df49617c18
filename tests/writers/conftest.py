"""Fixtures of the writers' tests."""

from __future__ import annotations

import sys

import pytest


@pytest.fixture(scope="module")
def no_bytecode():
    """Python writes no bytecode while a module's tests run: loading a generated package's
    scripts writes no __pycache__ into the package, which other tests read file by file."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sys, "dont_write_bytecode", True)
        yield
