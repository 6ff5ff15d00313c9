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
from typing import Callable, Iterable, Iterator, TypeVar

from facetex.core.context import current

T = TypeVar("T")
R = TypeVar("R")


def serial():
    """Within this block, :func:`imap` with no ``workers`` runs in the calling thread.

    For work that is itself one of many items run side by side (a job's items on
    all cores): nested pools there only add thread switches (15 % of a textured
    transform's CPU time, measured). The active run context, with ``serial`` set.
    """
    return current().derive(serial=True).active()


def cluster(client):
    """Within this block, reductions that can (averages) run as a map-reduce on the Dask ``client``'s
    cluster (see :func:`facetex.synthesis.prototype.summed_members`): the active run context, with it."""
    return current().derive(cluster=client).active()


def current_cluster():
    """The Dask client of the active run context (:func:`cluster`), or None."""
    return current().cluster


def default_workers() -> int:
    """Worker threads to use: the run's setting, else the CPUs this process may run on (1 inside :func:`serial`)."""
    ctx = current()
    if ctx.serial:
        return 1
    if ctx.settings.workers is not None:
        return ctx.settings.workers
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

    import cv2

    opencv_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # our threads fill the cores; OpenCV's own pool inside each would only contend
    try:
        yield from _pooled(fn, items, workers, contextvars)
    finally:
        cv2.setNumThreads(opencv_threads)


def _pooled(fn, items, workers, contextvars):
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: deque = deque()
        for item in items:  # each task in a copy of the caller's context (its settings, see ThreadSetting)
            pending.append(pool.submit(contextvars.copy_context().run, fn, item))
            if len(pending) >= 2 * workers:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
