"""Numbers printed for people (the commands' text output, not the written files).

A value that rounds to zero at the printed precision is shown as 0, without a minus sign:
``-0.0000 deg`` reads as a direction that is not there.
"""

from __future__ import annotations


def format_number(value: float, spec: str) -> str:
    """``format(value, spec)``; when that reads as zero (``-0.0000``, ``-0.000000e+00``), the
    zero's text without its minus sign (``0.0000``, or ``+0.0000`` for a ``+`` spec)."""
    text = format(value, spec)
    return format(0.0, spec) if float(text) == 0.0 else text


__all__ = ["format_number"]
