"""The run context: the settings and shared state of one run, instead of module globals.

A :class:`Context` holds what a run of facetex shares: its :class:`Settings`
(the pixel limit, worker threads), bounded caches (decoded images, texture
analyses, region colours, file hashes, loaded models), the provenance that
every PNG it writes carries, and the Dask cluster its reductions may use.

Verbs and jobs receive a context explicitly (``verb.run(inputs, output, values, ctx)``);
the library code below them reads the *active* one, :func:`current`: the one
entered with :meth:`Context.active` in this thread (and in the tasks
:func:`facetex.core.parallel.imap` hands to its threads), else a default
made, on first use, from the environment (``FACETEX_MAX_PIXELS``). Nothing
here runs at import time, and no other module keeps state of its own.

    >>> with Context(Settings(max_pixels=1000)).active():
    ...     current().settings.max_pixels
    1000
    >>> current().settings.max_pixels > 1000  # outside: the default
    True
"""

from __future__ import annotations

import contextvars
import os
import threading
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

#: Images above this many pixels are refused from the header, before any decoding.
DEFAULT_MAX_PIXELS = 80_000_000


@dataclass(frozen=True)
class Settings:
    """What a user may set for a run (plain values: a Dask worker receives them as they are).

    Attributes
    ----------
    max_pixels : int
        Images over this many pixels are refused before decoding (a decompression bomb).
    workers : int or None
        Threads for per-face work (None: every CPU this process may use).

    Examples
    --------
    >>> Settings(workers=2).with_(max_pixels=10_000_000)
    Settings(max_pixels=10000000, workers=2)
    >>> Settings(workers=0)
    Traceback (most recent call last):
    ...
    facetex.core.errors.FacetexError: workers: must be a whole number, 1 or more, got 0
    """

    max_pixels: int = DEFAULT_MAX_PIXELS
    workers: int | None = None

    def __post_init__(self):
        from facetex.core.errors import FacetexError

        if isinstance(self.max_pixels, bool) or not isinstance(self.max_pixels, int) or self.max_pixels < 1:
            raise FacetexError(f"must be a whole number of pixels, 1 or more, got {self.max_pixels!r}",
                               param="max_pixels")
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise FacetexError(f"must be a whole number, 1 or more, got {self.workers!r}", param="workers")

    @classmethod
    def from_environment(cls) -> "Settings":
        """The defaults, with ``FACETEX_MAX_PIXELS`` if it is set."""
        from facetex.core.errors import FacetexError

        text = os.environ.get("FACETEX_MAX_PIXELS")
        if text is None:
            return cls()
        try:
            return cls(max_pixels=int(text))
        except (ValueError, FacetexError):
            raise FacetexError(f"FACETEX_MAX_PIXELS must be a whole number of pixels, got {text!r}") from None

    def with_(self, **changes) -> "Settings":
        """These settings with some changed (None values leave a setting as it is)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


class Cache:
    """A bounded least-recently-used mapping, safe to share between threads."""

    def __init__(self, size: int):
        self.size = size
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key, default=None):
        with self._lock:
            if key not in self._items:
                return default
            self._items.move_to_end(key)
            return self._items[key]

    def put(self, key, value) -> None:
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)


@dataclass
class Context:
    """One run's settings and shared state (see the module notes).

    Attributes
    ----------
    settings : Settings
    images, analyses, regions, hashes, models : Cache
        Decoded shared images (read-only), texture analyses and region colours of shared images,
        file hashes, loaded model files; each bounded.
    provenance : dict or None
        What every PNG written in this context records of how it was made (a job sets it per item).
    cluster : object or None
        A Dask client the reductions (averages) may spread over.
    serial : bool
        Run per-face work in the calling thread (the item is one of many run side by side).
    locks : dict
        Named locks a run's items share (a table several items merge into).
    progress : bool
        Show progress bars (on a terminal).
    quiet : bool
        Say nothing on success (:meth:`say`; the default: the command line turns it off).
    warn : callable
        ``warn(line)``: where warnings and skipped faces are reported (default: standard error).
    describe : callable
        ``describe(error) -> line``: how a front end words a :class:`~facetex.core.errors.FacetexError`
        (the command line names flags and hints; the default: the error's own text).

    Examples
    --------
    A script that runs many faces on one thread, refusing images over 20 megapixels:

    >>> import facetex as ft
    >>> run = ft.Context(ft.Settings(max_pixels=20_000_000, workers=1))
    >>> with run.active():
    ...     face = ft.mirror(ft.shipped_prototype("young"))
    >>> face.size
    (600, 600)
    """

    settings: Settings = field(default_factory=Settings)
    images: Cache = field(default_factory=lambda: Cache(4))
    analyses: Cache = field(default_factory=lambda: Cache(8))
    regions: Cache = field(default_factory=lambda: Cache(8))
    hashes: Cache = field(default_factory=lambda: Cache(4096))
    models: Cache = field(default_factory=lambda: Cache(2))
    provenance: dict | None = None
    cluster: object | None = None
    serial: bool = False
    locks: dict = field(default_factory=dict)
    progress: bool = False
    quiet: bool = True
    warn: object = field(default=None, repr=False)
    describe: object = field(default=None, repr=False)

    def explain(self, error) -> str:
        """The line for ``error`` in this front end's words (see :attr:`describe`)."""
        return str(error) if self.describe is None else self.describe(error)

    def say(self, line: str) -> None:
        """A line of what was done, on standard output, unless :attr:`quiet`."""
        if not self.quiet:
            print(line, flush=True)

    def show(self, line: str) -> None:
        """A line that is the command's result (a table of faces to check): on standard output even when
        :attr:`quiet`."""
        print(line, flush=True)

    def report(self, line: str) -> None:
        """A warning or a skipped face, through :attr:`warn` (standard error by default)."""
        if self.warn is not None:
            self.warn(line)
        else:
            import sys

            print(f"facetex: {line}", file=sys.stderr)

    def derive(self, **changes) -> "Context":
        """A context for one part of this run (say, one job item): the same caches and locks, some fields
        changed (``provenance``, ``serial``, ``cluster``, ``settings``)."""
        return replace(self, **changes)

    def lock(self, name: str) -> threading.Lock:
        """The run's lock called ``name`` (made on first use)."""
        return self.locks.setdefault(name, threading.Lock())

    @contextmanager
    def active(self):
        """Within this block (in this thread and the tasks it hands to :func:`facetex.core.parallel.imap`),
        :func:`current` is this context."""
        token = _ACTIVE.set(self)
        try:
            yield self
        finally:
            _ACTIVE.reset(token)


_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("facetex-context", default=None)
_DEFAULT: list = []  # the process's default context, made on first use
_DEFAULT_LOCK = threading.Lock()


def current() -> Context:
    """The active :class:`Context`, or the process's default (made on first use from the environment)."""
    ctx = _ACTIVE.get()
    if ctx is not None:
        return ctx
    with _DEFAULT_LOCK:
        if not _DEFAULT:
            _DEFAULT.append(Context(Settings.from_environment()))
        return _DEFAULT[0]
