"""The navigation application: the topological map (SQLite), teaching keyframes, appearance
localization, planning, the per-cycle comparison of a view with a keyframe, and the navigator
that follows a path through a :class:`~topo_nav.nav.robot.Robot`. Built on
:mod:`topo_nav.homing`; imports without pybullet."""
