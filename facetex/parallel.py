"""Run independent per-face work on all local cores, with bounded memory.

Per-face work (decode, warp, analyse) is independent and the reductions are
sums, so threads suffice: OpenCV and NumPy release the GIL in their loops.
At most ``2 * workers`` results are in flight, so memory stays flat however
many faces there are.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class ThreadSetting:
    """A value a thread sets for the length of a ``with`` block (``default`` elsewhere and in other threads)."""

    def __init__(self, default=None):
        self._local = threading.local()
        self.default = default

    def get(self):
        return getattr(self._local, "value", self.default)

    @contextmanager
    def set(self, value):
        before = self.get()
        self._local.value = value
        try:
            yield
        finally:
            self._local.value = before


_serial = ThreadSetting(False)
_cluster = ThreadSetting(None)


def serial():
    """Within this block (in this thread), :func:`imap` with no ``workers`` runs in the calling thread.

    For work that is itself one of many items run side by side (a job's items on
    all cores): nested pools there only add thread switches (15 % of a textured
    transform's CPU time, measured).
    """
    return _serial.set(True)


def cluster(client):
    """Within this block (in this thread), reductions that can (averages) run as a map-reduce on the
    Dask ``client``'s cluster: see :func:`facetex.prototype.summed_members`."""
    return _cluster.set(client)


def current_cluster():
    """The Dask client set by :func:`cluster` in this thread, or None."""
    return _cluster.get()


def default_workers() -> int:
    """Worker threads to use: the CPUs this process may run on (1 inside :func:`serial`)."""
    if _serial.get():
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def imap(fn: Callable[[T], R], items: Iterable[T], workers: int | None = None) -> Iterator[R]:
    """``map(fn, items)`` on a thread pool, in order, with at most ``2 * workers`` pending."""
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers == 1:
        yield from map(fn, items)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: deque = deque()
        for item in items:
            pending.append(pool.submit(fn, item))
            if len(pending) >= 2 * workers:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
