"""Progress reporting: a tqdm bar on a terminal, silence elsewhere."""

from __future__ import annotations

import sys
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


def track(items: Iterable[T], total: int | None = None, desc: str = "", enabled: bool = False) -> Iterator[T]:
    """Iterate ``items``, showing a progress bar on stderr when ``enabled`` and stderr is a terminal."""
    if not enabled or not sys.stderr.isatty():  # no bar in logs and CI, nor the 40 ms of importing tqdm
        return iter(items)
    from tqdm import tqdm

    return iter(tqdm(items, total=total, desc=desc, unit="face", leave=False))
