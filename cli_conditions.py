"""The ``topo-nav goto`` options of the conditions between teach and repeat (``--lighting``,
``--kidnap``, ``--obstacle``, ``--camera``), declared here to keep ``cli.py`` short; the specs
are parsed by :func:`sim.conditions.parse_conditions` (bad ones: exit 2)."""

from __future__ import annotations

from typing import Annotated

import typer

from sim.spec import LIGHTING_PRESETS

LightingOpt = Annotated[str | None, typer.Option(
    metavar="PRESET",
    help=f"Repeat under other light than the teach run: a preset "
         f"({', '.join(LIGHTING_PRESETS)}) "
         "or field=value (ambient, diffuse, specular, direction=x:y:z, color=r:g:b), "
         "comma-separated, e.g. dusk or dim,warm.")]  # fmt: skip
KidnapOpt = Annotated[list[str] | None, typer.Option(
    metavar="T[:x,y,theta]",
    help="Kidnap: at robot time T \\[s] carry the robot to a free pose >= 2 m away near a "
         "taught node (drawn from --seed), or to x,y,theta \\[m, m, rad] with T:x,y,theta. "
         "Odometry does not know; the navigator is not told. Repeatable.")]  # fmt: skip
ObstacleOpt = Annotated[list[str] | None, typer.Option(
    metavar="x,y,r",
    help="A new cylinder x,y,r \\[m] (r in (0, 3], 1.2 m high, striped orange) the teach "
         "run did not have. Repeatable.")]  # fmt: skip
CameraOpt = Annotated[str | None, typer.Option(
    metavar="SPEC",
    help="Camera effects field=value,...: gain \\[x, 0.1-10], "
         "noise \\[grey levels sd, 0-64], "
         "blur \\[exposure s, 0-0.5: motion blur], drop, freeze \\[probability per frame], "
         "freeze_time \\[s, 0-5, default 0.6]; e.g. gain=1.4,noise=6,blur=0.05.")]  # fmt: skip


def goto_conditions(lighting: str | None, kidnap: list[str] | None,
                    obstacle: list[str] | None, camera: str | None):  # fmt: skip
    """The :class:`sim.conditions.Conditions` of the goto options (InputError: exit 2)."""
    from sim.conditions import parse_conditions

    return parse_conditions(lighting, kidnap or (), obstacle or (), camera)
