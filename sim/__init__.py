"""The PyBullet world: a differential-drive robot with a panoramic camera.

This package is one implementation of the robot the navigator in :mod:`topo_nav` talks to;
:mod:`topo_nav` never imports it. ``import sim`` is cheap and connects nothing: the names below
load their module (and PyBullet) on first use.

    from sim import World, SimRobot
    with World.from_spec("office") as world:
        robot = SimRobot(world)
        pano = robot.panorama()

Modules: ``spec`` (WorldSpec and its parts, lighting changes), ``worldfile`` (TOML format ->
WorldSpec, every field range-checked), ``world`` (World), ``camera``
(CameraParams, PanoramaCamera), ``robot`` (SimRobot, RobotParams), ``generate`` (random
worlds), ``grid`` (free space), ``textures``, ``shapes``, ``people``.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "World": "sim.world",
    "bundled_worlds": "sim.world",
    "resolve_spec": "sim.world",
    "SimRobot": "sim.robot",
    "RobotParams": "sim.robot",
    "CameraParams": "sim.camera",
    "WorldSpec": "sim.worldfile",
    "load_world_file": "sim.worldfile",
    "RandomWorldParams": "sim.generate",
    "random_world_spec": "sim.generate",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")
