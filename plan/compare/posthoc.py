"""Post hoc scoring of run directories (Section 3.4's method): every saved state of a free-play run
re-rendered and scored by each model, the reward trajectory that model would have given on the same
run.

Run directories are read through :mod:`plan.rundir.read_config` and :mod:`flatplay.runs` (trajectory), so this
module knows nothing of their layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from flatplay.envs import make_core
from flatplay.errors import FlatplayError, check
from flatplay.judges import judge_for
from flatplay import runs
from plan import rundir
from plan.compare.measures import normalized_entropy
from flatplay.scorers.fits import check_scorer_fits
from plan.compare.models import ScoredModel, score_states


def load_run(run_dir: str | Path):
    """``(core, states [T+1, D], config)`` of a finished run directory, read by
    :func:`plan.rundir.read_config` (whose ``env`` rebuilds the core) and
    :func:`flatplay.runs.read_trajectory` (every state)."""
    config = rundir.read_config(run_dir)
    core = make_core(config.env.name, **(config.env.params or {}))
    states = np.asarray(runs.read_trajectory(run_dir, core)["states"], dtype=np.float64)
    check(states.ndim == 2 and states.shape[1] == core.state_dim,
          f"posthoc run {str(run_dir)!r}: states must be [T+1, {core.state_dim}], got {states.shape}",
          FlatplayError)
    return core, states, config


def check_posthoc_fits(run_dir: str | Path, scorers: dict) -> None:
    """Refuse, before any scoring, a run directory that cannot be read (:func:`load_run`) or whose
    environment a model does not fit (:func:`flatplay.scorers.fits.check_scorer_fits`, the check of
    ``flatplay plan``): a ShapeGridWorld classifier cannot re-score a Tangram run."""
    core, _, config = load_run(run_dir)
    for spec, scorer in scorers.items():
        check_scorer_fits(scorer, core, config.env.name, what=f"model {spec} (posthoc run {str(run_dir)!r})")


def posthoc_scores(models: Sequence[ScoredModel], run_dir: str | Path) -> list[dict]:
    """Re-render every saved state of a run and score it with each model (Section 3.4). The image
    baseline of (2.22) is the run's initial observation. One dict per model: ``reward``,
    ``entropy`` (normalised), ``top_class``, ``top_prob`` (each ``[T+1]``),
    ``cumulative_reward`` and, where the env has a judge (:mod:`flatplay.judges`), ``judge`` (its
    verdict on the final state) and ``judge_agreed`` (it recognizes this model's final top class;
    the agreement of issue 12), else None for both."""
    core, states, _ = load_run(run_dir)
    first_image = core.render(states[:1])[0]
    for model in models:
        model.reset(states[0], first_image)
    scores = score_states(models, core, states)
    judge = judge_for(core)
    final = judge.judge(states[-1:]) if judge is not None else None
    out = []
    for model, s in zip(models, scores):
        probs = s["probs"]
        top = probs.argmax(-1)
        out.append({"run": str(run_dir), "label": model.label, "reward": s["reward"].tolist(),
                    "entropy": normalized_entropy(probs).tolist(),
                    "top_class": [model.categories[i] for i in top],
                    "top_prob": probs.max(-1).tolist(),
                    "cumulative_reward": float(s["reward"].sum()),
                    "judge": None if final is None else {"judge": judge.kind, **final.record(0),
                                                         "threshold": judge.plain_threshold()},
                    "judge_agreed": None if final is None else bool(final.recognizes([model.categories[top[-1]]])[0])})
    return out
