"""What the engines share: a safe XML parser, where q1..q18 sit in an engine's vectors, and
the loop that evaluates M(q) and g(q) configuration by configuration."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from lxml import etree

from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATE_NAMES, as_q

#: A safe parser for the files under judgement: no entities, no network, no huge trees.
SAFE_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)


@contextlib.contextmanager
def native_stderr_captured() -> Iterator[list[str]]:
    """Catch what native code (urdfdom's C++ parser in Pinocchio) prints straight to the
    process's stderr, file descriptor 2, which Python's ``sys.stderr`` never sees: the
    caller gets the lines (to put in its own one-line message) and the user sees none."""
    import tempfile

    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no fd 2 to redirect (an embedded interpreter)
        yield lines
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read(64 * 1024).decode("utf-8", "replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


def parse_file(path, source: str) -> etree._ElementTree:
    """``path`` parsed with :data:`SAFE_PARSER`; InputError naming ``source`` if malformed."""
    try:
        return etree.parse(str(path), SAFE_PARSER)
    except etree.XMLSyntaxError as exc:
        raise InputError(f"{source}: not well-formed XML ({exc})") from None


def check_size(source: str, engine: str, nq: int, auxiliary: int = 0) -> None:
    """An engine's configuration must have one entry per coordinate (18), and one per
    auxiliary coordinate the file declares (the wrist body's six)."""
    expected = len(COORDINATE_NAMES) + auxiliary
    if nq != expected:
        raise InputError(f"{source}: {engine} finds nq = {nq}; expected {expected}")


def welded_dynamics(mass: np.ndarray, force: np.ndarray, weld: np.ndarray, index: Sequence[int],
                    auxiliary: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """M (18, 18) and g (18,) of q1..q18 with the auxiliary coordinates following the weld:
    the weld's velocity Jacobian ``weld`` (rows, n) gives their rates from q1..q18's,
    ``u_aux = -W_aux^-1 W_q u_q``, so with ``T = [I; -W_aux^-1 W_q]`` these are ``T^T M T``
    and ``T^T g``: the dynamics of the tree whose ring and wrist body move as one, which is
    the paper's tree (the two share the ring's mass). ``mass`` (n, n) and ``force`` (n,) are
    the engine's, ``index`` and ``auxiliary`` the slots of q1..q18 and of the auxiliary
    coordinates in them."""
    index, auxiliary = list(index), list(auxiliary)
    follow = -np.linalg.solve(weld[:, auxiliary], weld[:, index])
    t = np.zeros((mass.shape[0], len(index)))
    t[index, np.arange(len(index))] = 1.0
    t[auxiliary] = follow
    return t.T @ mass @ t, t.T @ force


def coordinate_addresses(
    source: str, engine: str, address: Callable[[str], int | None]
) -> tuple[int, ...]:
    """Where q1..q18 sit in one of an engine's vectors: ``address(joint name)`` gives the
    index, or None when the engine has no such joint (an InputError naming ``source``)."""
    index = []
    for name in COORDINATE_NAMES:
        found = address(name)
        if found is None:
            raise InputError(f"{source}: {engine} finds no joint named {name!r} "
                             "(one per coordinate)")  # fmt: skip
        index.append(int(found))
    if len(set(index)) != len(index):
        raise InputError(f"{source}: {engine} puts two coordinates at one index ({index})")
    return tuple(index)


def dynamics_per_configuration(
    q, compute: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], index: Sequence[int]
) -> tuple[np.ndarray, np.ndarray]:
    """M (N, 18, 18) and g (N, 18), rows and columns q1..q18, at coordinates q (N, 18):
    ``compute(row)`` gives the engine's full mass matrix and gravity force at one
    configuration, in its own order, and ``index`` picks q1..q18 out of them."""
    q = as_q(q)
    index = list(index)
    grid = np.ix_(index, index)
    mass = np.empty((q.shape[0], 18, 18))
    force = np.empty((q.shape[0], 18))
    for k, row in enumerate(q):
        full_mass, full_force = compute(row)
        mass[k] = np.asarray(full_mass)[grid]
        force[k] = np.asarray(full_force)[index]
    return mass, force


__all__ = [
    "SAFE_PARSER", "check_size", "coordinate_addresses", "dynamics_per_configuration",
    "native_stderr_captured", "parse_file", "welded_dynamics",
]  # fmt: skip
