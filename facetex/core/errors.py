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
    param : str, optional
        The parameter at fault, by its Python name (``shape``, ``texture_mode``); prefixed to the
        message as ``param: message`` when no file is named. The command line shows it as the
        option's flag (``--texture-mode``).

    Examples
    --------
    >>> str(FacetexError("must be finite, got nan", param="shape"))
    'shape: must be finite, got nan'
    >>> str(FacetexError("no template beside the image", "a.jpg"))
    'a.jpg: no template beside the image'
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None, *, param: str | None = None,
                 hint: str | None = None):
        self.path = None if path is None else os.fspath(path)
        self.reason = message
        self.param = param
        #: A parameter that would get past the problem (``skip_bad``): the command line names its flag.
        self.hint = hint
        prefix = f"{self.path}: " if path is not None else f"{param}: " if param else ""
        super().__init__(prefix + message)
