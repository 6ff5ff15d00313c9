"""Progress reporting: a tqdm bar on a terminal, silence elsewhere."""

from __future__ import annotations

from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


def track(items: Iterable[T], total: int | None = None, desc: str = "", enabled: bool = False) -> Iterator[T]:
    """Iterate ``items``, showing a progress bar on stderr when ``enabled`` and stderr is a terminal."""
    if not enabled:
        return iter(items)
    from tqdm import tqdm

    # disable=None: tqdm turns itself off when stderr is not a terminal (CI, logs).
    return iter(tqdm(items, total=total, desc=desc, unit="face", disable=None, leave=False))
