"""Text files from other programs: the encodings labs' tools save in, detected, and bounded.

Batch files and tables come from WebMorph, Excel and text editors: UTF-8 with or without a byte-order
mark, UTF-16 with one (Excel's "Unicode text"), or Windows' cp1252. :func:`decode_text` tells them apart
and refuses what is not text (a NUL byte outside UTF-16).
"""

from __future__ import annotations

import os

from facetex.core.errors import FacetexError

#: A batch file or table larger than this is not one (a text file of 100 000 rows is about 10 MB).
MAX_TEXT_BYTES = 64 * 2 ** 20


def decode_text(data: bytes, path: str | os.PathLike | None = None) -> str:
    """``data`` as text: UTF-16 or UTF-8 by its byte-order mark, else UTF-8, else cp1252.

    Examples
    --------
    >>> decode_text("naïve".encode("utf-16"))
    'naïve'
    >>> decode_text("naïve".encode("cp1252")), decode_text(b"\\xef\\xbb\\xbfplain")
    ('naïve', 'plain')
    """
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            raise FacetexError("is not valid UTF-16 text", path) from None
    if b"\x00" in data:
        raise FacetexError("holds a NUL byte: not a text file (or UTF-16 without its byte-order mark)", path)
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")


def read_text(path: str | os.PathLike, what: str = "text file") -> str:
    """The text of ``path`` (see :func:`decode_text`); missing, unreadable or oversized files are a
    :class:`FacetexError` naming the file."""
    from facetex.core.files import read_bytes

    try:
        size = os.path.getsize(path)
    except OSError:
        size = 0
    if size > MAX_TEXT_BYTES:
        raise FacetexError(f"{what} is {size / 2 ** 20:.0f} MB; a {what} over {MAX_TEXT_BYTES // 2 ** 20} MB "
                           "is not one", path)
    return decode_text(read_bytes(path, what), path)
