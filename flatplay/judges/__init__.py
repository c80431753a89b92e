"""Judges: observers independent of every reward model that say whether a creation is recognizable,
and as what (ARCHITECTURE "Interfaces": ``judge(env core, states) -> (category, score, recognized)``;
issue 12, Section 1).

* :func:`judge_for` ``(core) -> Judge | None``: the calibrated judge of an env (None where the env
  has none); :meth:`Judge.judge` ``(states [N, D]) -> Verdicts(category, score, recognized)``,
  ``Judge.categories``, ``Judge.threshold``.
* :func:`judge` ``(core, states) -> Verdicts``: the same in one call (ConfigError without a judge).
* :func:`summary_verdict` ``(core, state, top_class) -> dict | None``: the judge's verdict on a
  run's final state and whether it agrees with the reward model, as ``summary.json`` stores it.
* :func:`flatplay.judges.run.judge_run` ``(run_dir, every=None) -> dict``: a run directory judged
  post hoc, and whether the reward model and the judge agree.

Judges per env (one line each in :data:`JUDGES`, added with :func:`register_judge`):
ShapeGridWorld: :class:`~flatplay.judges.shapegrid.ChamferJudge` (chamfer nearest neighbours
against digit templates); Tangram: :class:`~flatplay.judges.tangram.SilhouetteJudge` (silhouette
IoU against the figure library).
"""

from __future__ import annotations

import functools
import importlib
import json
from typing import Any

import numpy as np

from flatplay.envs import make_core
from flatplay.errors import ConfigError
from flatplay.judges.base import Judge, Verdicts, youden_threshold

__all__ = ["JUDGES", "Judge", "Verdicts", "judge", "judge_class", "judge_for", "register_judge",
           "summary_verdict", "youden_threshold"]

# env name -> (module, judge class)
JUDGES: dict[str, tuple[str, str]] = {
    "shapegrid": ("flatplay.judges.shapegrid", "ChamferJudge"),
    "tangram": ("flatplay.judges.tangram", "SilhouetteJudge"),
}


def register_judge(env: str, module: str, cls: str) -> None:
    """Make ``module.cls`` (a :class:`Judge` subclass taking ``(core)``) the judge of env ``env``."""
    JUDGES[env] = (module, cls)
    _cached.cache_clear()


def judge_class(env: str) -> type[Judge] | None:
    """The judge class of env ``env``, or None if it has none."""
    if env not in JUDGES:
        return None
    module, cls = JUDGES[env]
    return getattr(importlib.import_module(module), cls)


def judge_for(core: Any) -> Judge | None:
    """The calibrated judge of ``core``'s env, or None where the env has no judge.

    Its threshold comes from the stored calibration of the judge's configuration (the file
    ``$FLATPLAY_CALIBRATION`` names, if set, then ``flatplay/judges/calibration.json``); a
    configuration nobody stored (another grid size, a subset of pieces) is
    calibrated now, in memory, the same way without the robustness checks (ShapeGridWorld: about
    30 s with its 7,438 templates; Tangram: a few; ``judge.calibration["stored"]`` says which).
    Judges are cached per env and parameters.
    """
    if core.name not in JUDGES:
        return None
    return _cached(core.name, json.dumps(core.params_dict(), sort_keys=True))


@functools.lru_cache(maxsize=16)
def _cached(env: str, params: str) -> Judge:
    # imported here, not at the top: `python -m flatplay.judges.calibrate` runs that module as
    # __main__, which must not be imported by the package first
    from flatplay.judges.calibrate import calibrate, stored_entry

    judge_ = judge_class(env)(make_core(env, **json.loads(params)))
    entry = stored_entry(judge_.key())
    if entry is None:
        entry = {**calibrate(judge_, checks=False), "stored": False}
    else:
        entry = {**entry, "stored": True}
    judge_.set_calibration(entry)
    return judge_


def judge(core: Any, states: np.ndarray) -> Verdicts:
    """The verdicts of ``core``'s judge on ``states [N, D]`` (ConfigError if the env has none)."""
    found = judge_for(core)
    if found is None:
        raise ConfigError(f"{core.title} has no judge (judges exist for {sorted(JUDGES)})")
    return found.judge(states)


def summary_verdict(core: Any, state: np.ndarray, top_class: str | None = None) -> dict[str, Any] | None:
    """The judge's verdict on one state ``[D]`` (a run's final state) as plain JSON data, or None
    where the env has no judge: ``{"judge", "category", "score", "recognized", "threshold",
    "agreed"}`` (``threshold`` None where calibration found none: nothing is recognized). ``agreed``: the reward model's ``top_class`` is recognized (None without one).
    What free play writes into ``summary.json["judge"]`` and ``flatplay judge`` reports."""
    found = judge_for(core)
    if found is None:
        return None
    verdict = found.judge(np.asarray(state, dtype=np.float64)[None])
    agreed = None if top_class is None else bool(verdict.recognizes([top_class])[0])
    return {"judge": found.kind, **verdict.record(0), "threshold": found.plain_threshold(), "agreed": agreed}
