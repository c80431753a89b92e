"""Sweeps (``flatplay sweep``): grids or random samples of free-play runs, locally or on Ray
(the Section 3.3 grid search; the alpha/beta/tau grids of Section 3.4).

- :mod:`plan.sweep.config`: the sweep config (axes, search, seeds, metrics, resources).
- :mod:`plan.sweep.settings`: settings, their ids and each run's ``flatplay plan`` arguments.
- :mod:`plan.sweep.worker`: one run, as a worker process or Ray task plays it.
- :mod:`plan.sweep.executors`: local worker processes, or Ray tasks.
- :mod:`plan.sweep.results`: sweep.csv, summary.csv / summary.md, best.yaml.
- :mod:`plan.sweep.plots`: each metric against each axis.
- :mod:`plan.sweep.cli`: the command line, ``main(argv) -> int``.
"""
