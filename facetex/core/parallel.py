"""Run independent per-face work on all local cores, with bounded memory.

Per-face work (decode, warp, analyse) is independent and the reductions are
sums, so threads suffice: OpenCV and NumPy release the GIL in their loops.
At most ``2 * workers`` results are in flight, so memory stays flat however
many faces there are.
"""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class ThreadSetting:
    """A value set for the length of a ``with`` block (``default`` elsewhere), in this thread and in the
    tasks :func:`imap` runs for it: a context variable, so work handed to a pool sees the setting of the
    code that handed it (a job's provenance reaches the frames a continuum writes on its own threads)."""

    def __init__(self, default=None):
        import contextvars

        self._var = contextvars.ContextVar(f"facetex-setting-{id(self)}", default=default)
        self.default = default

    def get(self):
        return self._var.get()

    @contextmanager
    def set(self, value):
        token = self._var.set(value)
        try:
            yield
        finally:
            self._var.reset(token)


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
    Dask ``client``'s cluster: see :func:`facetex.synthesis.prototype.summed_members`."""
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
    import contextvars

    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: deque = deque()
        for item in items:  # each task in a copy of the caller's context (its settings, see ThreadSetting)
            pending.append(pool.submit(contextvars.copy_context().run, fn, item))
            if len(pending) >= 2 * workers:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
