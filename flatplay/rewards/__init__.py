"""Reward terms for free play (thesis Section 2.3).

* :class:`SemanticsReward`: the (regularized) semantics-entropy reward (2.5), (2.22)-(2.24).
* :func:`rair` and :class:`Regularity`: the regularity reward RaIR (2.25)-(2.28), (C.1).
* :class:`TotalReward` and :class:`Weighted`: the weighted sum of named terms (2.29), with weight
  schedules, identical-state dedupe and the score cache (:mod:`flatplay.rewards.total`).
* :mod:`flatplay.rewards.entropy`: softmax with temperature and normalised entropy in float64.
* :mod:`flatplay.rewards.closeness` (imported on its own): the closeness reward (3.1).

A reward term has ``name``, ``needs_images``, ``reset(initial_state, initial_image)`` and
``__call__(states [N, D], images uint8 [N, h, w, 3] | None) -> float64 [N]``; optionally
``evaluate``, ``diagnostics`` and ``reached`` (docs/INTERFACES.md, :mod:`flatplay.rewards.total`).
"""

from flatplay.rewards.entropy import entropy, log_softmax, normalize_entropy, softmax
from flatplay.rewards.regularity import Regularity, rair
from flatplay.rewards.semantics import SemanticsReward
from flatplay.rewards.total import TotalReward, Weighted, weighted_sum

__all__ = ["Regularity", "SemanticsReward", "TotalReward", "Weighted", "entropy", "log_softmax",
           "normalize_entropy", "rair", "softmax", "weighted_sum"]
