"""The reward models under comparison and how they score states and images.

A model is a loaded scorer wrapped in semantics-reward settings (a
:class:`flatplay.rewards.semantics.SemanticsReward`: temperature tau, baselines alpha_l/beta_i of
(2.22), prompts) under a label. Every model scores the same states; each distinct state is rendered
once (:func:`flatplay.envs.core.unique_states`).
"""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from flatplay.envs.core import unique_states
from flatplay.errors import check
from flatplay.rewards.semantics import SemanticsReward
from plan.compare.config import ModelEntry

PROMPT_KEYS = ("prefix", "suffix", "post_suffix", "baseline", "baseline_mode")


class ScoredModel(Protocol):
    """A reward model under comparison: a scorer, optionally wrapped in semantics-reward settings.

    ``evaluate`` returns at least ``probs [N, C]`` and ``reward [N]`` (the dict of
    ``SemanticsReward.evaluate``, docs/INTERFACES.md "Rewards"); ``reset`` sets the episode
    baselines of (2.22).
    """

    label: str
    categories: list[str]

    def reset(self, initial_state: np.ndarray | None, initial_image: np.ndarray | None) -> None: ...

    def evaluate(self, states: np.ndarray | None, images: np.ndarray) -> dict: ...


@dataclasses.dataclass
class RewardModel:
    """A reward term with ``evaluate`` (``flatplay.rewards.semantics.SemanticsReward``: a scorer with
    its semantics-reward settings tau, alpha_l, beta_i, prompts) under a label."""

    term: Any
    label: str
    categories: list[str]

    def reset(self, initial_state, initial_image) -> None:
        self.term.reset(initial_state, initial_image)

    def evaluate(self, states, images) -> dict:
        out = self.term.evaluate(states, images)
        return {"probs": np.asarray(out["probs"], dtype=np.float64),
                "reward": np.asarray(out["reward"], dtype=np.float64)}


# --- building models from the config -------------------------------------------------------------


def default_label(spec: str) -> str:
    """A short label for a spec: the checkpoint's folder/file stem, or the openclip model name."""
    if spec.startswith(("openclip:", "builtin:")):
        return spec
    p = Path(spec)
    return p.parent.name if p.stem in ("export", "last", "best", "model") and p.parent.name else p.stem


def reward_kwargs(reward: dict) -> dict:
    """SemanticsReward keyword arguments from a model entry's ``reward`` (``prompts`` flattened)."""
    reward = dict(reward or {})
    prompts = reward.pop("prompts", None) or {}
    check(isinstance(prompts, dict), "models[].reward.prompts must be a mapping (prefix, suffix, ...)")
    unknown = [k for k in prompts if k not in PROMPT_KEYS]
    check(not unknown, f"models[].reward.prompts has unknown keys {unknown} (allowed: {list(PROMPT_KEYS)})")
    return {**prompts, **reward}


def build_model(entry: ModelEntry, scorer, label: str) -> RewardModel:
    """A model under comparison from a loaded scorer and the entry's semantics-reward settings."""
    kwargs = reward_kwargs(entry.reward)
    allowed = set(inspect.signature(SemanticsReward).parameters) - {"scorer", "categories"}
    unknown = sorted(set(kwargs) - allowed)
    check(not unknown, f"model {label!r}: unknown reward settings {unknown} (allowed: {sorted(allowed)})")
    term = SemanticsReward(scorer, categories=entry.categories, **kwargs)
    return RewardModel(term=term, label=label, categories=list(term.categories))


def load_models(entries: Sequence[ModelEntry], device: str = "cpu",
                batch_size: int = 256) -> tuple[list[RewardModel], dict[str, Any]]:
    """Load every scorer once per spec and wrap it with each entry's settings: ``(models, scorers)``
    (``scorers`` by spec, in the order of first use)."""
    from flatplay.scorers import load_scorer  # torch: only when models are loaded

    scorers: dict[str, Any] = {}
    models, labels = [], set()
    for entry in entries:
        check(isinstance(entry.spec, str) and bool(entry.spec), "models[].spec must be a non-empty string")
        if entry.spec not in scorers:
            scorers[entry.spec] = load_scorer(entry.spec, device=device, batch_size=batch_size)
        label = entry.label or default_label(entry.spec)
        check(label not in labels, f"models: label {label!r} is used twice; give each entry a label")
        labels.add(label)
        models.append(build_model(entry, scorers[entry.spec], label))
    return models, scorers


# --- scoring -------------------------------------------------------------------------------------


def score_states(models: Sequence[ScoredModel], core, states: np.ndarray, *, chunk: int = 256,
                 tick: Callable[[int], None] | None = None) -> list[dict]:
    """Score ``states [..., D]`` with every model, rendering each distinct state once.

    Returns one dict per model with ``probs [..., C]`` and ``reward [...]``. ``tick(n)`` is called
    after each rendered chunk of ``n`` states (the progress bar).
    """
    states = np.asarray(states, dtype=np.float64)
    lead = states.shape[:-1]
    flat = states.reshape(-1, states.shape[-1])
    first, inverse, _ = unique_states(core, flat)
    unique = flat[first]
    parts: list[list[dict]] = [[] for _ in models]
    for s in range(0, len(unique), chunk):
        block = unique[s:s + chunk]
        images = core.render(block)
        for m, model in enumerate(models):
            parts[m].append(model.evaluate(block, images))
        if tick is not None:
            tick(len(block))
    out = []
    for m in range(len(models)):
        probs = np.concatenate([p["probs"] for p in parts[m]])[inverse]
        reward = np.concatenate([p["reward"] for p in parts[m]])[inverse]
        out.append({"probs": probs.reshape(*lead, -1), "reward": reward.reshape(lead)})
    return out


def score_images(models: Sequence[ScoredModel], images: np.ndarray, *, chunk: int = 256) -> list[dict]:
    """Score user images ``uint8 [N, h, w, 3]`` with every model (no states)."""
    out = []
    for model in models:
        parts = [model.evaluate(None, images[s:s + chunk]) for s in range(0, len(images), chunk)]
        out.append({"probs": np.concatenate([p["probs"] for p in parts]),
                    "reward": np.concatenate([p["reward"] for p in parts])})
    return out
