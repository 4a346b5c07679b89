"""The paper's studies: the point-landmark world and its simulation study (Figs. 4-7), grid
image databases (Vardy's Bielefeld layout) and the homing evaluation over them (Table I,
Figs. 9, 10, 13) with its plots. Built on :mod:`topo_nav.homing`; nothing in :mod:`topo_nav.nav`
depends on it."""
