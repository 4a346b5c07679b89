"""Route regression at scale: ``topo-nav sweep`` on Dask distributed.

``cases`` (the TOML cases format, frozen values), ``suites`` (smoke, standard, full, generated
from seeds), ``tasks`` (teach one case's map, run one repeat: what a Dask worker runs),
``metrics`` (lateral RMSE and nDTW, pure numpy), ``engine`` (``run_sweep``: the task graph on a
local or remote Dask cluster, faults, results written as they arrive, resume) and the report
(``report``, ``junit``, ``plots``). The cases format is in ``docs/sweep-cases.md``. ``topo_nav``
never imports this package.
"""
