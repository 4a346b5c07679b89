"""Generated world families beyond ``random:SEED``: each a seeded generator of a
:class:`~sim.spec.WorldSpec` (docs/world-format.md, "World families").

- ``field:SEED`` (:mod:`sim.families.field`): natural outdoor scenes;
- ``warehouse:SEED`` (:mod:`sim.families.warehouse`): large halls with rows of identical
  shelving;
- ``plain:SEED`` (:mod:`sim.families.plain`): a long corridor of identical doors with plain
  rooms off it.
"""

from __future__ import annotations

from collections.abc import Callable

from sim.families.field import field_world_spec
from sim.families.plain import plain_world_spec
from sim.families.warehouse import warehouse_world_spec
from sim.spec import WorldSpec

#: ``NAME:SEED`` world specs of the families: NAME -> generator(seed).
FAMILIES: dict[str, Callable[[int], WorldSpec]] = {
    "field": field_world_spec,
    "warehouse": warehouse_world_spec,
    "plain": plain_world_spec,
}
