"""The homing core: panorama geometry, SIFT features, the rotation vote, the homing laws, drive.

Pure functions over numpy arrays (no map, no robot, no simulator). A panorama flows
``panorama`` -> ``features`` -> ``outliers`` (the vote, a visual compass) -> ``laws`` (SSVS and
the others) -> ``drive`` (a differential-drive command). ``synthetic`` makes seeded panoramas
for tests and benchmarks. The model and sign convention: ``docs/homing-math.md``.
"""

from topo_nav.homing.drive import DriveParams, drive_command
from topo_nav.homing.features import FeatureParams, Features, extract_features, match_features
from topo_nav.homing.laws import METHODS, homing_vector
from topo_nav.homing.outliers import OutlierResult, reject_outliers
from topo_nav.homing.panorama import (
    RingModel,
    bearing_of_column,
    column_of_bearing,
    make_unwrap_tables,
    unwrap,
    wrap_angle,
)

__all__ = [
    "METHODS",
    "DriveParams",
    "FeatureParams",
    "Features",
    "OutlierResult",
    "RingModel",
    "bearing_of_column",
    "column_of_bearing",
    "drive_command",
    "extract_features",
    "homing_vector",
    "make_unwrap_tables",
    "match_features",
    "reject_outliers",
    "unwrap",
    "wrap_angle",
]
