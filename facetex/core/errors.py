"""The one exception type for user mistakes.

Anything a researcher can cause by giving facetex a bad file, a bad option or
an impossible request raises :class:`FacetexError` with a one-line message that
names the file and the problem. The CLI prints that line and exits non-zero;
everything else (a real bug) is left to raise with its traceback.
"""

from __future__ import annotations

import os


class FacetexError(Exception):
    """A user-facing error: bad input file, bad option, impossible request.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    path : str or os.PathLike, optional
        The file concerned; prefixed to the message as ``path: message``.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        self.reason = message
        super().__init__(message if path is None else f"{self.path}: {message}")
