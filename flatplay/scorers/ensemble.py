"""Ensembles of reward models: the scorer ``ensemble:SPEC,SPEC,...`` (issues 20 and 21).

Each SPEC is any other :func:`flatplay.scorers.load_scorer` spec (``builtin:NAME``, a checkpoint
file, ``openclip:...``); the members are loaded with the same device, precision, batch size and
prompts. The ensemble's belief is the mean of its members' beliefs (a deep ensemble, Lakshminarayanan
et al. 2017)::

    p(c | o) = 1/K sum_k softmax_c(z_k(o))          z_k: member k's logits

and its logits are ``log p(c | o)``, so the semantics reward (2.5) at temperature 1 (the classifier
default) takes the entropy of the members' mean belief. Member k's logits are its own: a flatnet's
classifier logits, a CLIP model's ``logit_scale * S_c(image, prompt)`` over its prompts (CLIP at
tau = 1 / logit_scale, 0.01 for the models trained here). Where one member is confidently wrong and
the others are not (a blind spot of one model that a planner can exploit), the mean belief is flatter
and the reward lower; where all agree, it is what each says.

The ensemble is a classifier with fixed classes: every member must have the same categories in the
same order, and the members must fit the same renders (equal render specs, or none). Its ``meta``
holds the keys on which all members agree (e.g. ``categories``, ``render``), ``kind: "ensemble"``
and ``members`` (the member specs). When every member can read states directly
(:meth:`state_logits`, flatnets on the ShapeGridWorld grid) so can the ensemble, bit for bit what its
renders give.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.rewards.entropy import log_softmax
from flatplay.scorers.base import state_reader

MAX_MEMBERS = 64
_PER_MEMBER = ("architecture", "train_config", "kind", "members")  # never taken as shared metadata


def split_members(rest: str) -> list[str]:
    """The member specs of ``ensemble:REST`` (comma-separated, surrounding spaces dropped)."""
    members = [m.strip() for m in rest.split(",")]
    check(len(members) >= 2 and all(members),
          f"scorer: ensemble:{rest} needs two or more comma-separated member specs, e.g. "
          "ensemble:builtin:digits,model.safetensors")
    check(len(members) <= MAX_MEMBERS, f"scorer: an ensemble takes at most {MAX_MEMBERS} members, got {len(members)}")
    nested = [m for m in members if m.startswith("ensemble:")]
    if nested:
        raise ConfigError(f"scorer: an ensemble member cannot be an ensemble ({nested[0]!r})")
    return members


def _log_mean_softmax(logits: list[np.ndarray]) -> np.ndarray:
    """``log(1/K sum_k softmax(z_k))`` row by row, float32 ``[N, C]`` (log-sum-exp, no underflow)."""
    logp = np.stack([log_softmax(np.asarray(z, dtype=np.float64), 1.0) for z in logits])  # [K, N, C]
    top = logp.max(axis=0)
    return (top + np.log(np.exp(logp - top).mean(axis=0))).astype(np.float32)


class EnsembleScorer:
    """The mean belief of several scorers (see the module docstring); made by ``load_scorer``."""

    def __init__(self, members: list[Any], specs: list[str]):
        check(len(members) == len(specs) >= 2, "ensemble: needs two or more members")
        first = [str(c) for c in members[0].categories]
        metas = [getattr(m, "meta", None) or {} for m in members]
        for spec, m, meta in zip(specs[1:], members[1:], metas[1:]):
            theirs = [str(c) for c in m.categories]
            check(theirs == first, f"scorer: ensemble members must share their categories in order: {specs[0]} has "
                                   f"{first}, {spec} has {theirs}")
            check(meta.get("render") == metas[0].get("render"),
                  f"scorer: ensemble members must be trained on the same renders: {specs[0]} has render spec "
                  f"{metas[0].get('render')}, {spec} has {meta.get('render')}")
        self.members, self.specs = list(members), list(specs)
        self.categories = first
        self.input_size = tuple(members[0].input_size)
        shared = {k: v for k, v in metas[0].items()
                  if k not in _PER_MEMBER and all(k in o and o[k] == v for o in metas[1:])}
        self.meta: dict[str, Any] = {**shared, "kind": "ensemble", "categories": first, "members": list(specs)}
        sizes = [getattr(m, "chunk_size", None) or getattr(m, "batch_size", None) for m in members]
        self.chunk_size = min((s for s in sizes if s), default=None)

    def logits(self, images: np.ndarray) -> np.ndarray:
        """``uint8 [N, h, w, 3]`` -> ``float32 [N, C]``: the log of the members' mean belief."""
        return _log_mean_softmax([m.logits(images) for m in self.members])

    def state_logits(self, core: Any) -> Callable[[np.ndarray], np.ndarray] | None:
        """``states -> logits`` for ``core`` when every member reads states (else None: render)."""
        readers = []
        for m in self.members:
            reader = state_reader(m, core)
            if reader is None:
                return None
            readers.append(reader)

        def state_logits(states: np.ndarray) -> np.ndarray:
            return _log_mean_softmax([read(states) for read in readers])
        return state_logits

    def __repr__(self) -> str:
        return f"EnsembleScorer({', '.join(self.specs)})"


def ensemble_from_spec(rest: str, options: Any) -> EnsembleScorer:
    """``ensemble:REST``: load every member with ``options`` (device, precision, batch size, prompts)."""
    from flatplay.scorers import load_scorer

    specs = split_members(rest)
    members = []
    for spec in specs:
        try:
            members.append(load_scorer(spec, device=options.device, precision=options.precision,
                                       batch_size=options.batch_size, categories=options.categories,
                                       prefix=options.prefix, suffix=options.suffix, compile=options.compile))
        except FlatplayError as err:
            raise type(err)(f"ensemble member {spec}: {err}") from None
    return EnsembleScorer(members, specs)
