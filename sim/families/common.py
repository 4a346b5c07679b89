"""What the world families share: (min, max) parameter checks, the free-space grid of a
candidate spec, and places at free cells."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim import grid as gridlib
from sim.spec import WorldSpec
from topo_nav.checks import COUNT, Range, check_value
from topo_nav.errors import InputError

#: Radius the families' connectivity checks inflate obstacles by (the World's default) [m].
ROBOT_RADIUS = 0.25
#: Cell of the families' connectivity grid (the World's default) [m].
GRID_RESOLUTION = 0.05


def check_pairs(obj: object, **ranges: Range) -> None:
    """Check (min, max) pair fields of a parameter dataclass: each value in its range, min <= max.

    Raises:
        InputError: naming the class and the field.
    """
    for name, allowed in ranges.items():
        pair = getattr(obj, name)
        label = f"{type(obj).__name__}.{name}"
        if not (isinstance(pair, tuple) and len(pair) == 2):
            raise InputError(f"expected {label} a (min, max) pair, got {pair!r}")
        for v in pair:
            check_value(label, v, allowed)
        if pair[0] > pair[1]:
            raise InputError(f"expected {label} (min, max) with min <= max, got {pair!r}")


def check_seed(family: str, seed: object) -> int:
    """The seed as an int, or InputError naming the family."""
    if isinstance(seed, np.integer):
        seed = int(seed)
    check_value(f"{family} world seed", seed, COUNT)
    return int(seed)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """The inflated free-space grid of a spec and its 4-connected components.

    Attributes:
        grid: the inflated occupancy grid.
        labels: (rows, cols) component labels, 0 = occupied.
        n: number of free components.
    """

    grid: gridlib.OccupancyGrid
    labels: NDArray[np.int32]
    n: int

    @classmethod
    def of(cls, spec: WorldSpec) -> FreeSpace:
        occ = gridlib.rasterize(spec, GRID_RESOLUTION)
        inflated = gridlib.inflate(occ, ROBOT_RADIUS + GRID_RESOLUTION / 2)
        n, labels = gridlib.components(~inflated.occupied)
        return cls(inflated, labels, n)

    def connected(self, points=()) -> bool:
        """One free component, and every point in it (points: (x, y) [m])."""
        if self.n != 1:
            return False
        return all(self.grid.free_at([pt])[0] for pt in points)

    def nearest(self, x: float, y: float) -> tuple[float, float]:
        """The centre of the free cell nearest (x, y) [m]."""
        rows, cols = np.nonzero(self.labels)
        xy = self.grid.centers(rows, cols)
        k = int(np.argmin((xy[:, 0] - x) ** 2 + (xy[:, 1] - y) ** 2))
        return float(xy[k, 0]), float(xy[k, 1])

    def random_free(self, rng: np.random.Generator) -> tuple[float, float]:
        """A random free cell's centre [m]."""
        rows, cols = np.nonzero(self.labels)
        k = int(rng.integers(len(rows)))
        x, y = self.grid.centers(rows[k], cols[k])
        return float(x), float(y)


def compass_places(free: FreeSpace, bounds: tuple[float, float, float, float],
                   inset: float) -> dict[str, tuple[float, float]]:
    """Nine places ``sw``, ``s``, ``se``, ``w``, ``centre``, ``e``, ``nw``, ``n``, ``ne``: the free
    cells nearest a 3 x 3 grid of points ``inset`` [m] inside ``bounds`` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = bounds
    xs = (x0 + inset, (x0 + x1) / 2, x1 - inset)
    ys = (y0 + inset, (y0 + y1) / 2, y1 - inset)
    names = (("sw", "s", "se"), ("w", "centre", "e"), ("nw", "n", "ne"))
    return {names[j][i]: free.nearest(xs[i], ys[j]) for j in range(3) for i in range(3)}
