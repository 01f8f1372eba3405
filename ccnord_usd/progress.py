"""Progress bars with ETA (tqdm) on standard error; silent when ``quiet`` or not a terminal under ``--json``."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress(items: Iterable[T], *, total: int | None = None, desc: str = "", quiet: bool = False) -> Iterator[T]:
    """Iterate ``items`` with a progress bar showing count, rate and ETA."""
    if quiet:
        yield from items
        return
    from tqdm import tqdm

    yield from tqdm(items, total=total, desc=desc, unit="it", dynamic_ncols=True, mininterval=0.5, leave=True)
