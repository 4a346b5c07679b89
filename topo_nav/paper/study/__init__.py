"""The paper's simulation study (its Figs. 4-7) in the point-landmark world, as files.

:func:`run_study` (:mod:`~topo_nav.paper.study.run`) writes the figures, ``study.json`` and
``study.md``; see that module for what each figure shows. Its pieces: gain tuning
(:mod:`~topo_nav.paper.study.tuning`), fields over a grid (:mod:`~topo_nav.paper.study.fields`),
the figures (:mod:`~topo_nav.paper.study.figures`) and the tables
(:mod:`~topo_nav.paper.study.report`).
"""

from topo_nav.paper.study.fields import error_fields, grid, log_fit, rotation_vote_maps
from topo_nav.paper.study.report import study_markdown
from topo_nav.paper.study.run import FIGURES, PAPER, StudyParams, StudyResult, run_study
from topo_nav.paper.study.tuning import initial_gain, tune_gain

__all__ = [
    "FIGURES",
    "PAPER",
    "StudyParams",
    "StudyResult",
    "error_fields",
    "grid",
    "initial_gain",
    "log_fit",
    "rotation_vote_maps",
    "run_study",
    "study_markdown",
    "tune_gain",
]
