"""Running a producer of byte chunks one step ahead of the writer that consumes them.

:func:`ahead` moves a generator (parse, solve, format: what ``solve --input`` and ``motion``
do per block) into a thread, a bounded queue of ``depth`` chunks between it and the caller.
The writer's ``write`` and ``fsync`` and numpy's loops release the GIL, so on a machine with
two cores the next block is read, solved and formatted while the last is written. Memory
stays bounded (``depth`` chunks in flight); an exception in the producer is raised in the
caller, in order, after the chunks before it; a caller that stops early (a failed write)
stops the producer.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterable, Iterator

_DONE = object()


def ahead(chunks: Iterable[bytes], depth: int = 2) -> Iterator[bytes]:
    """The chunks of ``chunks``, produced in a background thread up to ``depth`` ahead."""
    box: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                box.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for chunk in chunks:
                if not put(chunk):
                    return
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, raised there
            put((_DONE, exc))
            return
        put((_DONE, None))

    worker = threading.Thread(target=produce, name="meii-model-producer", daemon=True)
    worker.start()
    try:
        while True:
            item = box.get()
            if isinstance(item, tuple) and len(item) == 2 and item[0] is _DONE:
                if item[1] is not None:
                    raise item[1]
                return
            yield item
    finally:
        stop.set()
        worker.join()


__all__ = ["ahead"]
