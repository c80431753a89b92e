"""``flatplay view``: a static site over free-play runs, seeds folders, sweeps and compare outputs.

- :mod:`plan.viewer.discover`: what the given folders hold.
- :mod:`plan.viewer.data`: the fields, step records and config a page shows (no absolute paths).
- :mod:`plan.viewer.frames`: per-step images rendered from ``trajectory.npz`` with the env core.
- :mod:`plan.viewer.pages`: the HTML; ``static/``: the page scripts and style sheet.
- :mod:`plan.viewer.site`: ``build_site(dirs, out)``, written to a temporary folder and renamed.
- :mod:`plan.viewer.cli`: the command.
"""
