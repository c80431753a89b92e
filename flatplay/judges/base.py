"""What every judge is (ARCHITECTURE "Interfaces": ``judge(env core, states) -> (category, score,
recognized)``): an observer of finished creations that is independent of every reward model.

A judge maps states ``[N, D]`` to a score per category ``[N, C]`` in ``[0, 1]`` (higher: more like
that category). Its verdict on a state is the best category, that category's score, and whether the
score passes the judge's calibrated threshold: "recognized as c" means the best category is c *and*
the score passes (issue 12, Section 1). The threshold is not a free parameter: it is calibrated on
the env's true creations and on random arrangements of its reset distribution
(:mod:`flatplay.judges.calibrate`) and stored with the judge (``flatplay/judges/calibration.json``).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any, ClassVar, Sequence

import numpy as np

from flatplay.envs import make_core
from flatplay.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Verdicts:
    """A judge's verdicts on ``N`` states: ``category`` (the best category of each), ``score``
    (float ``[N]``, that category's score in [0, 1]) and ``recognized`` (bool ``[N]``: the score
    passes the judge's threshold)."""

    category: list[str]
    score: np.ndarray
    recognized: np.ndarray

    def __len__(self) -> int:
        return len(self.category)

    def recognizes(self, categories: Sequence[str | None]) -> np.ndarray:
        """bool ``[N]``: state i is recognized as ``categories[i]`` (its best category is that one and
        its score passes the threshold). ``None`` (no class, e.g. a reward model without one) is
        never recognized."""
        if len(categories) != len(self):
            raise ConfigError(f"recognizes: got {len(categories)} categories for {len(self)} verdicts")
        return np.array([bool(r) and c is not None and str(c) == b
                         for r, c, b in zip(self.recognized, categories, self.category)], dtype=bool)

    def record(self, i: int) -> dict[str, Any]:
        """Verdict ``i`` as plain JSON data."""
        return {"category": self.category[i], "score": float(self.score[i]),
                "recognized": bool(self.recognized[i])}


class Judge(abc.ABC):
    """Base class of the judges. Subclasses set ``kind``, fill ``categories`` and implement
    :meth:`scores` and :meth:`settings`.

    ``threshold`` is set by :func:`flatplay.judges.judge_for` from the stored calibration (or a
    calibration computed for a configuration nobody stored); a judge built directly gets it as an
    argument, ``nan`` meaning "not calibrated" (then :meth:`judge` recognizes nothing, which is what
    calibration itself needs: scores only).
    """

    kind: ClassVar[str]  # "silhouette", "chamfer": the name calibration entries and reports use
    max_random: ClassVar[float | None] = None  # calibration's cap on random arrangements recognized (None: plain Youden)

    def __init__(self, core: Any, threshold: float = math.nan, **options: Any):
        self.core = core
        self.options = dict(options)  # the constructor's keyword options (rebuilt() passes them on)
        self.categories: list[str] = []
        self.threshold = float(threshold)
        self.calibration: dict[str, Any] | None = None

    def rebuilt(self, core: Any) -> "Judge":
        """The same judge (same options, same threshold) for another core."""
        out = type(self)(core, self.threshold, **self.options)
        out.calibration = self.calibration
        return out

    @abc.abstractmethod
    def scores(self, states: np.ndarray) -> np.ndarray:
        """Scores ``[N, C]`` in [0, 1] of states ``[N, D]`` for every category (higher: better)."""

    @abc.abstractmethod
    def settings(self) -> dict[str, Any]:
        """Everything the scores depend on besides the states, as plain JSON data: the key of the
        judge's calibration entry (its own options and the env parameters it reads)."""

    def key(self) -> dict[str, Any]:
        """The calibration key: env, judge kind and :meth:`settings`."""
        return {"env": self.core.name, "judge": self.kind, **self.settings()}

    def calibration_core(self) -> Any:
        """The core whose true creations and reset distribution calibrate this judge: the env with
        only the parameters in :meth:`settings` (so the threshold depends on the key alone)."""
        return make_core(self.core.name, **self.settings().get("env_params", {}))

    def calibration_creations(self, core: Any, rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
        """The true creations calibration scores (default: the env's held-out true creations)."""
        return core.true_creations(rng, 1000, "heldout")

    def validation_sets(self, core: Any, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, list[str]]]:
        """The true creations by source (calibration pools them and reports each); default: one set,
        :meth:`calibration_creations`."""
        return {"true": self.calibration_creations(core, rng)}

    def damaged_creations(self, core: Any, states: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Damaged copies of true creations by kind (calibration reports how many are still
        recognized; they do not move the threshold). Default: none."""
        return {}

    def set_calibration(self, entry: dict[str, Any]) -> None:
        """Take the threshold (and the numbers that justify it) from a calibration entry."""
        self.threshold = float(entry["threshold"])
        self.calibration = entry

    def judge(self, states: np.ndarray) -> Verdicts:
        """Verdicts on states ``[N, D]`` (or one state ``[D]``)."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim == 1:
            states = states[None]
        if states.ndim != 2 or states.shape[1] != self.core.state_dim:
            raise ConfigError(f"judge: states must be [N, {self.core.state_dim}] for {self.core.title}, "
                              f"got shape {states.shape}")
        if len(states):
            best, score = self.best(states)
        else:
            best, score = np.zeros(0, dtype=np.int64), np.zeros(0)
        recognized = score >= self.threshold  # False while the threshold is nan
        return Verdicts([self.categories[i] for i in best], np.asarray(score, dtype=np.float64), recognized)

    def best(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(index [N], score [N])`` of each state's best category (default: the highest score)."""
        s = self.scores(states)
        best = s.argmax(1)
        return best, s[np.arange(len(s)), best]

    def plain_threshold(self) -> float | None:
        """The threshold as JSON data: None while it is nan (nothing is recognized)."""
        return self.threshold if math.isfinite(self.threshold) else None

    def describe(self) -> dict[str, Any]:
        """The judge as plain JSON data (for summaries and reports)."""
        out = {"judge": self.kind, "threshold": self.plain_threshold(), "categories": list(self.categories)}
        if self.calibration is not None:
            out["calibration"] = {k: v for k, v in self.calibration.items() if k != "key"}
        return out


def youden_threshold(true_scores: np.ndarray, true_correct: np.ndarray,
                     random_scores: np.ndarray, max_random: float | None = None) -> tuple[float, float]:
    """The threshold ``t`` that best separates true creations from random arrangements, and its
    Youden index ``J = TPR - FPR``.

    TPR is the share of true creations whose best category is right (``true_correct``) with score
    ``>= t``, FPR the share of random arrangements with score ``>= t``. Every ``t`` between two
    consecutive observed scores gives the same rates; among the optimal ones the midpoint of the first
    range of optimal thresholds is returned (for separated sets: halfway between the best random arrangement and
    the worst correctly judged true creation). Where no threshold does better than recognizing nothing
    (``J <= 0``: the judge cannot tell creations from random arrangements, e.g. on a 4 x 1 grid) the
    threshold is ``nan``: nothing is recognized. ``max_random``: only thresholds that recognize at most
    this share of the random arrangements are considered (the best J under that cap).
    """
    true_scores = np.asarray(true_scores, dtype=np.float64)
    true_correct = np.asarray(true_correct, dtype=bool)
    random_scores = np.asarray(random_scores, dtype=np.float64)
    if not len(true_scores) or not len(random_scores):
        raise ConfigError("calibration needs at least one true creation and one random arrangement")
    cand = np.unique(np.concatenate([true_scores, random_scores, [np.inf]]))
    hits = true_scores[true_correct]
    tpr = (len(hits) - np.searchsorted(np.sort(hits), cand, "left")) / len(true_scores)
    fpr = (len(random_scores) - np.searchsorted(np.sort(random_scores), cand, "left")) / len(random_scores)
    j = tpr - fpr
    if max_random is not None:
        j = np.where(fpr <= max_random + 1e-12, j, -np.inf)
    if j.max() <= 1e-12:
        return float("nan"), 0.0
    best = j >= j.max() - 1e-12
    lo = int(np.argmax(best))
    hi = lo
    while hi + 1 < len(cand) and best[hi + 1]:  # the first run of optimal thresholds
        hi += 1
    below = cand[lo - 1] if lo > 0 else min(0.0, cand[0])
    top = cand[hi] if np.isfinite(cand[hi]) else (cand[hi - 1] if hi > 0 else 1.0)
    return float((below + top) / 2), float(j.max())
