"""The project's errors: one base class, a few subclasses a caller can act on."""

from __future__ import annotations


class TopoNavError(Exception):
    """Base class of every error topo-nav raises on purpose."""


class InputError(TopoNavError, ValueError):
    """An argument has the wrong shape, dtype, range or value.

    Messages name what was expected and what came, e.g.
    ``expected a panorama of shape (H, W) or (H, W, 3), got (480, 640, 4)``.
    """


class DegenerateInputError(TopoNavError):
    """Too little usable data for the requested computation.

    Raised, for example, when a homing law gets fewer matches than it needs, or every match is
    an outlier. A controller catches it and stops or re-localizes instead of driving on a NaN.
    """


class DependencyNotInstalled(TopoNavError, ImportError):
    """An optional dependency is missing; the message carries the install hint."""


class WorldSpecError(TopoNavError):
    """A world spec string or world file is wrong.

    The message names the file, the entry and the field, e.g.
    ``worlds/office.toml: [[box]] #3: field 'size': expected 3 numbers, got 2``.
    """


class MapFileError(TopoNavError):
    """A map file is missing, not a map, of another schema version, or truncated."""


class DatabaseError(TopoNavError):
    """An image database folder is empty, mixes image sizes, or lacks poses."""


class RobotLost(TopoNavError):
    """The navigator cannot tell where it is (localization below its confidence threshold)."""
