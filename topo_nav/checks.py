"""Range checks for parameter dataclasses and options, with the project's error messages.

Every parameter group validates itself in ``__post_init__``, so a bad value fails where it is
made, with a message naming the field, the range and the value. Either the ranges are declared
at the fields (``Annotated[type, Range, unit]``) and the class is decorated with :func:`checked`
(below ``@dataclass``, so the generated ``__init__`` runs the check), or they are passed to
:func:`check_fields` in ``__post_init__``::

    @dataclass(frozen=True)
    @checked
    class FollowParams:
        cruise: Annotated[float, POSITIVE, "m/s"] = 0.25
        pass_cycles: Annotated[int, POSITIVE_COUNT] = 2

    FollowParams(cruise=-1)  # InputError: expected FollowParams.cruise to be a number > 0, got -1
"""

from __future__ import annotations

import functools
import math
import typing
from dataclasses import dataclass
from typing import Annotated

from topo_nav.errors import InputError

__all__ = [
    "ANGLE",
    "COUNT",
    "FINITE",
    "FRACTION",
    "NON_NEGATIVE",
    "POSITIVE",
    "POSITIVE_ANGLE",
    "POSITIVE_COUNT",
    "POSITIVE_FRACTION",
    "Range",
    "check_declared",
    "check_fields",
    "check_value",
    "checked",
    "declared_ranges",
    "declared_unit",
]


@dataclass(frozen=True)
class Range:
    """An allowed interval of a number.

    Attributes:
        lo, hi: bounds (``-inf``/``inf`` for none).
        lo_open, hi_open: the bound itself is excluded.
        integer: the value must be an ``int`` (not a bool).
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def contains(self, value: object) -> bool:
        """Whether ``value`` is a finite number (an int if ``integer``) inside the range."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        v = float(value)
        if not math.isfinite(v):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    def describe(self) -> str:
        """The range in words, e.g. ``'an integer >= 1'`` or ``'in (0, 1]'``."""
        kind = "an integer" if self.integer else "a number"

        def num(v: float) -> str:  # an integer bound exactly (4294967295, not 4.29497e+09)
            return str(int(v)) if self.integer and float(v).is_integer() else f"{v:g}"

        if math.isinf(self.lo) and math.isinf(self.hi):
            return f"{kind}" if self.integer else "a finite number"
        if math.isinf(self.hi):
            return f"{kind} {'>' if self.lo_open else '>='} {num(self.lo)}"
        if math.isinf(self.lo):
            return f"{kind} {'<' if self.hi_open else '<='} {num(self.hi)}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{kind} in {left}{num(self.lo)}, {num(self.hi)}{right}"


FINITE = Range()
POSITIVE = Range(0.0, lo_open=True)
NON_NEGATIVE = Range(0.0)
FRACTION = Range(0.0, 1.0)
POSITIVE_FRACTION = Range(0.0, 1.0, lo_open=True)
ANGLE = Range(0.0, math.pi)
POSITIVE_ANGLE = Range(0.0, math.pi, lo_open=True)
COUNT = Range(0, integer=True)
POSITIVE_COUNT = Range(1, integer=True)


def check_value(label: str, value: object, allowed: Range) -> None:
    """Raise :class:`InputError` unless ``value`` lies in ``allowed``.

    Args:
        label: what the value is, as the user would name it (``'FollowParams.cruise'``,
            ``'--spacing'``, ``'random:SEED'``).
        value: the value to check.
        allowed: its range.
    """
    if not allowed.contains(value):
        raise InputError(f"expected {label} to be {allowed.describe()}, got {value!r}")


def check_fields(obj: object, **ranges: Range) -> None:
    """Check fields of a dataclass instance against ranges (``field=Range``)."""
    values = vars(obj)
    for name, allowed in ranges.items():
        check_value(f"{type(obj).__name__}.{name}", values[name], allowed)


@functools.cache
def _declared(cls: type) -> dict[str, tuple[Range, str | None]]:
    hints = typing.get_type_hints(cls, include_extras=True)
    out: dict[str, tuple[Range, str | None]] = {}
    for name, hint in hints.items():
        if typing.get_origin(hint) is not Annotated:
            continue
        meta = hint.__metadata__
        ranges = [m for m in meta if isinstance(m, Range)]
        units = [m for m in meta if isinstance(m, str)]
        if ranges:
            out[name] = (ranges[0], units[0] if units else None)
    return out


def declared_ranges(cls: type) -> dict[str, Range]:
    """The ranges declared at the fields of ``cls`` (``Annotated[type, Range, ...]``)."""
    return {name: r for name, (r, _) in _declared(cls).items()}


def declared_unit(cls: type, name: str) -> str | None:
    """The unit declared at field ``name`` of ``cls`` (``Annotated[type, Range, unit]``)."""
    return _declared(cls)[name][1]


def check_declared(obj: object) -> None:
    """Check every field of a dataclass instance that declares its range
    (``Annotated[type, Range, ...]``)."""
    check_fields(obj, **declared_ranges(type(obj)))


def checked(cls: type) -> type:
    """Class decorator (below ``@dataclass``): after ``__init__`` the instance checks the ranges
    declared at its fields (:func:`check_declared`), then runs the class's own ``__post_init__``
    if it has one (for checks across fields)."""
    own = cls.__dict__.get("__post_init__")

    def __post_init__(self) -> None:
        check_declared(self)
        if own is not None:
            own(self)

    cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
    return cls
