"""World specs by name: bundled worlds, world files and the generated families.

:func:`resolve_spec` turns the text a user writes (``office``, ``path/to/world.toml``,
``random:SEED``, ``field:SEED``, ``warehouse:SEED``, ``plain:SEED``) into a
:class:`~sim.spec.WorldSpec`, with no PyBullet; :class:`sim.world.World` builds it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from sim.families import FAMILIES
from sim.generate import random_world_spec
from sim.spec import WorldSpec
from sim.worldfile import load_world_file
from topo_nav.errors import WorldSpecError

WORLDS_DIR = Path(__file__).parent / "worlds"

#: The generated world families: ``NAME:SEED`` -> the generator of NAME.
GENERATORS: dict[str, Callable[[int], WorldSpec]] = {"random": random_world_spec, **FAMILIES}

_FORMS = ", ".join(f"{name}:SEED" for name in GENERATORS)


def bundled_worlds() -> tuple[str, ...]:
    """Names of the worlds shipped in ``sim/worlds``."""
    return tuple(sorted(f.stem for f in WORLDS_DIR.glob("*.toml")))


def family_of(text: str) -> str | None:
    """The generated family a spec string names (``"field"`` for ``field:3``), else None."""
    name = text.split(":", 1)[0]
    return name if ":" in text and name in GENERATORS else None


def resolve_spec(spec: str | Path | WorldSpec, *, seed: int | None = None) -> WorldSpec:
    """Turn a spec string into a :class:`WorldSpec`.

    Args:
        spec: a bundled world's name, a path to a ``.toml`` world file, ``NAME:SEED`` for a
            generated family (``random``, ``field``, ``warehouse``, ``plain``; SEED an integer
            >= 0), or ``random`` together with ``seed``; a WorldSpec is returned as it is.
        seed: the seed of ``random``; only random worlds take one.

    Raises:
        WorldSpecError: unknown name (the message lists the bundled worlds and the forms), bad
            seed, or a bad world file.
    """
    if isinstance(spec, WorldSpec):
        if seed is not None:
            raise WorldSpecError("a seed only applies to random worlds, got a WorldSpec")
        return spec
    text = str(spec)
    if text == "random":
        if seed is None:
            raise WorldSpecError("world 'random' needs a seed: use random:SEED or seed=N")
        return random_world_spec(seed)
    family = family_of(text)
    if family is not None:
        raw = text.split(":", 1)[1]
        try:
            value = int(raw)
        except ValueError:
            value = None
        if value is None or value < 0:
            raise WorldSpecError(
                f"world {text!r}: expected {family}:SEED with SEED an integer >= 0, got {raw!r}"
            )
        if seed is not None and (family != "random" or seed != value):
            raise WorldSpecError(f"world {text!r}: conflicting seed={seed}")
        return GENERATORS[family](value)
    if seed is not None:
        raise WorldSpecError(f"world {text!r}: a seed only applies to random worlds")
    if text in bundled_worlds():
        return load_world_file(WORLDS_DIR / f"{text}.toml")
    path = Path(text)
    if path.suffix.lower() == ".toml" or path.exists():
        return load_world_file(path)
    raise WorldSpecError(
        f"unknown world {text!r}: expected a bundled world ({', '.join(bundled_worlds())}), "
        f"a path to a .toml world file, or {_FORMS}"
    )
