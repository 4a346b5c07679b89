"""Looking at runs: Rerun recordings of teach and goto (:mod:`topo_nav.viz.rerun_log`)."""
