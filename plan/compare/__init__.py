"""Model comparison (``flatplay compare``): how noisy each reward model is and how much false
confidence it puts on random arrangements (Sections 3.2, 3.4.8, Appendix E, Fig. 3.1, H.1).

It never plans: every model scores the same states, drawn from one seed.

- :mod:`plan.compare.config`: the config sections naming what to compare (models, env, image sets).
- :mod:`plan.compare.models`: reward models under comparison; scoring states (each distinct state
  rendered once) and images.
- :mod:`plan.compare.samples`: random arrangements, true creations, random rollouts, image folders.
- :mod:`plan.compare.measures`: noise, FP/TP entropy and accuracy, gap, class preference.
- :mod:`plan.compare.resolution`: the resolution study on grid envs (Fig. 3.1).
- :mod:`plan.compare.statistics`: seeded bootstrap intervals.
- :mod:`plan.compare.posthoc`: re-scoring saved run directories (Section 3.4).
- :mod:`plan.compare.run`: one comparison -> the metrics document.
- :mod:`plan.compare.report`: metrics.json, metrics.csv, report.md and plots.
- :mod:`plan.compare.cli`: the command line, ``main(argv) -> int``.
"""
