"""The PyBullet world: a differential-drive robot with a panoramic camera.

This package is one implementation of the robot the navigator in :mod:`topo_nav` talks to. It is
filled by the simulation issue; :mod:`topo_nav` never imports it.
"""
