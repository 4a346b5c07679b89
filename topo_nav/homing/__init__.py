"""The homing core: panorama geometry, SIFT features, the rotation vote, the homing laws, drive.

Pure functions over numpy arrays (no map, no robot, no simulator). A panorama flows
``panorama`` -> ``features`` -> ``outliers`` (the vote, a visual compass) -> ``laws`` (SSVS and
the others) -> ``drive`` (a differential-drive command). ``synthetic`` makes seeded panoramas
for tests and benchmarks. The public names are re-exported by :mod:`topo_nav`. The model and
sign convention: ``docs/homing-math.md``.
"""
