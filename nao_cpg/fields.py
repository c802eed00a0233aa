"""Checked settings: numeric dataclass fields that carry their bounds, and the one check of them
(no ROS). A frozen dataclass declares ``name: float = bounded(default, ...)`` and calls
``check_bounded(self, prefix)`` in ``__post_init__``; every such field is then a finite number within
its bounds (stored as float, or int with ``integer=True``), or the ValueError names it and says
what it needs, e.g. ``StopRule.window_s must be >= 0, got -1``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cache

import numpy as np


def check(cond: bool, message: str) -> None:
    """ValueError(``message``) unless ``cond``."""
    if not cond:
        raise ValueError(message)


def is_number(v) -> bool:
    """True for an int or float (numpy's too), not for a bool."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


@dataclass(frozen=True)
class Bounds:
    """What a numeric field accepts: ``low``/``high`` inclusive unless ``open_low``/``open_high``;
    None is unbounded on that side."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    integer: bool = False
    unit: str = ""

    def needs(self) -> str:
        """What the bounds need, in words: ``> 0``, ``>= 10 Hz``, ``in [0.5, 1.6]``, ``in (-30, 30)``."""
        unit = f" {self.unit}" if self.unit else ""
        if self.low is not None and self.high is not None:
            return (f"in {'(' if self.open_low else '['}{self.low:g}, {self.high:g}{')' if self.open_high else ']'}"
                    f"{unit}")
        if self.low is not None:
            return f"{'>' if self.open_low else '>='} {self.low:g}{unit}"
        if self.high is not None:
            return f"{'<' if self.open_high else '<='} {self.high:g}{unit}"
        return ""

    def admits(self, v: float) -> bool:
        above = self.low is None or (v > self.low if self.open_low else v >= self.low)
        below = self.high is None or (v < self.high if self.open_high else v <= self.high)
        return above and below

    def checked(self, name: str, v) -> float | int:
        """``v`` as float (int with ``integer``), or the ValueError naming ``name`` (the message is
        built only then: a Drive is checked every tick an input ramps)."""
        if self.integer:
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))):
                raise ValueError(f"{name} must be an integer {self.needs()}, got {v!r}")
            v = int(v)
        else:
            if not (is_number(v) and math.isfinite(float(v))):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            v = float(v)
        if not self.admits(v):
            raise ValueError(f"{name} must be {'an integer ' if self.integer else ''}{self.needs()}, got {v!r}")
        return v


def bounded(default: float, low: float | None = None, high: float | None = None, *, open_low: bool = False,
            open_high: bool = False, integer: bool = False, unit: str = ""):
    """A dataclass field holding a number within bounds (see ``Bounds``), checked by ``check_bounded``."""
    return field(default=default, metadata={"bounds": Bounds(low, high, open_low, open_high, integer, unit)})


@cache  # a Drive is made every tick an input ramps: its fields are read once
def bounds_of(cls) -> dict[str, Bounds]:
    """The ``Bounds`` of each bounded field of the dataclass ``cls``, by field name."""
    return {f.name: f.metadata["bounds"] for f in fields(cls) if "bounds" in f.metadata}


def check_bounded(obj, prefix: str = "") -> None:
    """Check (and normalise to float or int) every bounded field of the frozen dataclass ``obj``; the
    ValueError names the field as ``prefix + name``."""
    for name, b in bounds_of(type(obj)).items():
        object.__setattr__(obj, name, b.checked(prefix + name, getattr(obj, name)))
