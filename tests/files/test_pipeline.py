"""A producer run ahead in a thread: its chunks in order, its error where it happened, and
stopped when the consumer stops."""

from __future__ import annotations

import threading

import pytest

from meii_model.errors import InputError
from meii_model.files.pipeline import ahead


def test_chunks_come_in_order_and_the_error_after_the_chunks_before_it():
    def produce():
        yield from (b"a", b"b", b"c")
        raise InputError("line 4: bad")

    got = []
    with pytest.raises(InputError, match="line 4"):
        for chunk in ahead(produce()):
            got.append(chunk)
    assert got == [b"a", b"b", b"c"]


def test_a_consumer_that_stops_stops_the_producer():
    made = []

    def produce():
        for k in range(1000):
            made.append(k)
            yield k

    chunks = ahead(produce(), depth=2)
    assert next(chunks) == 0
    chunks.close()  # e.g. a failed write
    assert len(made) <= 5
    assert not any(t.name == "meii-model-producer" for t in threading.enumerate())
