"""Progress bars for the long CLI stages (GA generations, studies, calibration): tqdm's, on stderr,
and only when stderr is a terminal (in a log file, a pipe or a test the stages' log lines say it all)."""
from __future__ import annotations

from typing import Iterable, TypeVar

from tqdm import tqdm

T = TypeVar("T")


def bar(total: int, what: str) -> tqdm:
    """A bar of ``total`` steps, labelled ``what`` (``update(n)`` moves it on, ``close()`` ends it)."""
    return tqdm(total=total, desc=what, unit="", leave=False, disable=None, dynamic_ncols=True)


def tracked(items: Iterable[T], total: int, what: str) -> Iterable[T]:
    """``items`` as they come, with a bar of ``total``."""
    with bar(total, what) as b:
        for item in items:
            b.update(1)
            yield item
