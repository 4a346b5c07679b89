"""topo-nav: visual topological navigation with an omnidirectional camera.

The library: panorama geometry, SIFT features on panoramas, the rotation-vote outlier rejection
(a visual compass), the homing laws of Liu, Pradalier and Siegwart (T-RO 2013) with SSVS as the
workhorse, and the drive mapping. It imports without pybullet; the simulator lives in ``sim``.

Quick tour::

    from topo_nav import extract_features, match_features, reject_outliers, homing_vector

    home = extract_features(home_panorama)          # once, when the keyframe is taught
    now = extract_features(panorama)                # every control cycle
    i, j = match_features(now, home)
    inliers, rotation = reject_outliers(now.bearings[i], home.bearings[j])
    i, j = i[inliers], j[inliers]
    u = homing_vector("ssvs", now.bearings[i], now.scales[i], home.bearings[j], home.scales[j])
"""

from topo_nav.errors import (
    DegenerateInputError,
    DependencyNotInstalled,
    InputError,
    TopoNavError,
)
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

__version__ = "0.1.0"

__all__ = [
    "METHODS",
    "DegenerateInputError",
    "DependencyNotInstalled",
    "DriveParams",
    "FeatureParams",
    "Features",
    "InputError",
    "OutlierResult",
    "RingModel",
    "TopoNavError",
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
