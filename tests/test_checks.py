"""topo_nav.checks: ranges in words and the errors of bad values."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from topo_nav.checks import FRACTION, POSITIVE, POSITIVE_COUNT, Range, check_fields
from topo_nav.errors import InputError


@dataclass(frozen=True)
class _Params:
    speed: float = 0.2
    cycles: int = 3
    share: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, speed=POSITIVE, cycles=POSITIVE_COUNT, share=FRACTION)


def test_defaults_pass():
    assert _Params().cycles == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": 0.0}, "expected _Params.speed to be a number > 0, got 0.0"),
        ({"speed": math.nan}, "expected _Params.speed to be a number > 0, got nan"),
        ({"speed": "fast"}, "expected _Params.speed to be a number > 0, got 'fast'"),
        ({"cycles": 0}, "expected _Params.cycles to be an integer >= 1, got 0"),
        ({"cycles": 2.0}, "expected _Params.cycles to be an integer >= 1, got 2.0"),
        ({"cycles": True}, "expected _Params.cycles to be an integer >= 1, got True"),
        ({"share": 1.5}, "expected _Params.share to be a number in [0, 1], got 1.5"),
    ],
)
def test_bad_values_name_field_range_and_value(kwargs, message):
    with pytest.raises(InputError) as info:
        _Params(**kwargs)
    assert str(info.value) == message


def test_open_bounds():
    r = Range(0.0, 1.0, lo_open=True, hi_open=True)
    assert r.describe() == "a number in (0, 1)"
    assert not r.contains(0.0) and not r.contains(1.0) and r.contains(0.5)
    assert Range(hi=3).describe() == "a number <= 3"
    assert not Range(hi=3).contains(math.inf)
