"""The comparison's measures: reward noise, false/true-positive entropy, class preference.

The thesis judged reward models by hand (Section 3.2, Fig. 3.4; Section 3.4.8, Fig. 3.13-3.16;
Appendix E, Fig. E.1/E.2; Fig. H.1). These functions compute the same quantities on the same samples
for every model, so that models can be compared number by number:

* noise (Section 3.2.1, Fig. 3.4): per random rollout the normalised entropy trajectory, its
  *roughness* (mean absolute change per step), how often the top class flips, and the step at which
  the starting class is lost;
* false-positive entropy (Section 3.2.2): mean normalised entropy on random arrangements;
  true-positive entropy and accuracy on true creations; the gap FP - TP, the thesis's adversarial
  performance (Section 3.4.8);
* class preference (Section 3.2.3, Fig. H.1): histogram of top classes on random arrangements, its
  normalised entropy and the largest share.

The first part works on plain arrays (``probs [..., C]``); :func:`measure` scores the samples of
:mod:`plan.compare.samples` with every model and summarises each with bootstrap intervals.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np

from flatplay.errors import check
from flatplay.rewards.entropy import entropy
from plan.compare.models import ScoredModel, score_images, score_states
from plan.compare.samples import Samples
from plan.compare.statistics import Bootstrap

# --- measures on probability arrays --------------------------------------------------------------


def normalized_entropy(probs: np.ndarray) -> np.ndarray:
    """H(p) / log(C) of distributions ``probs [..., C]``: 0 confident, 1 uniform.

    The negative of the semantics-entropy reward (2.5), normalised (Section 2.3.4) so that models
    with different numbers of categories can be compared.
    """
    return np.clip(entropy(probs, axis=-1, normalize=True), 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class RolloutNoise:
    """Noise of one model over random rollouts (Section 3.2.1, Fig. 3.4, E.1/E.2).

    ``entropy [R, T+1]`` normalised entropy per step; per rollout ``roughness [R]`` (mean |dH| per
    step), ``flips [R]`` (number of steps at which the top class changes), ``flip_rate [R]``
    (flips / T), ``lost_step [R]`` (first step whose top class differs from the one at step 0; NaN
    when it is never lost) and ``start_class [R]``.
    """

    entropy: np.ndarray
    top_class: np.ndarray
    roughness: np.ndarray
    flips: np.ndarray
    flip_rate: np.ndarray
    lost_step: np.ndarray
    start_class: np.ndarray


def rollout_noise(probs: np.ndarray) -> RolloutNoise:
    """Noise metrics of ``probs [R, T+1, C]``: R rollouts of T steps each, step 0 the true creation."""
    probs = np.asarray(probs, dtype=np.float64)
    check(probs.ndim == 3 and probs.shape[1] >= 2,
          f"rollout probs must be [rollouts, steps+1 >= 2, classes], got shape {probs.shape}")
    h = normalized_entropy(probs)
    top = probs.argmax(-1)
    steps = probs.shape[1] - 1
    roughness = np.abs(np.diff(h, axis=1)).mean(1)
    flips = (top[:, 1:] != top[:, :-1]).sum(1)
    lost = top[:, 1:] != top[:, :1]
    lost_step = np.where(lost.any(1), lost.argmax(1) + 1, np.nan).astype(np.float64)
    return RolloutNoise(entropy=h, top_class=top, roughness=roughness, flips=flips,
                        flip_rate=flips / steps, lost_step=lost_step, start_class=top[:, 0])


@dataclasses.dataclass(frozen=True)
class ClassPreference:
    """Top-class histogram on random arrangements (Section 3.2.3, Fig. H.1).

    ``entropy`` is the normalised entropy of the histogram (1: no preference, 0: always one class),
    ``largest_share`` the fraction of samples given to the most preferred class.
    """

    counts: np.ndarray
    entropy: float
    largest_share: float
    preferred: int


def class_preference(top_class: np.ndarray, n_classes: int) -> ClassPreference:
    """The :class:`ClassPreference` of top classes ``[N]`` over ``n_classes`` classes."""
    top = np.asarray(top_class, dtype=np.int64).ravel()
    check(top.size > 0, "class preference needs at least one sample")
    counts = np.bincount(top, minlength=n_classes)[:n_classes]
    share = counts / counts.sum()
    return ClassPreference(counts=counts, entropy=float(normalized_entropy(share)),
                           largest_share=float(share.max()), preferred=int(share.argmax()))


def accuracy_per_sample(probs: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """1.0 where the top class is the label, 0.0 where not, NaN where the label is unknown (< 0)."""
    top = np.asarray(probs).argmax(-1)
    labels = np.asarray(labels)
    return np.where(labels >= 0, (top == labels).astype(np.float64), np.nan)


def label_indices(names: Sequence[str | None], categories: Sequence[str]) -> np.ndarray:
    """Index of each name in ``categories`` (case-insensitive), -1 where it is not a category."""
    lookup = {c.strip().lower(): i for i, c in enumerate(categories)}
    return np.array([lookup.get(str(n).strip().lower(), -1) if n is not None else -1 for n in names],
                    dtype=np.int64)


# --- JSON-able summaries with intervals ----------------------------------------------------------


def set_summary(probs: np.ndarray, labels: np.ndarray | None = None, boot: Bootstrap = Bootstrap()) -> dict:
    """Entropy, top probability and (with labels) accuracy of one sample set, each with an interval."""
    out = {"entropy": boot.mean(normalized_entropy(probs)), "top_prob": boot.mean(np.asarray(probs).max(-1))}
    if labels is not None:
        acc = accuracy_per_sample(probs, labels)
        if not np.all(np.isnan(acc)):
            out["accuracy"] = boot.mean(acc)
    return out


def noise_summary(noise: RolloutNoise, boot: Bootstrap = Bootstrap()) -> dict:
    """JSON-able noise metrics (Section 3.2.1): means with intervals and the entropy trajectories."""
    lost = noise.lost_step
    return {
        "roughness": boot.mean(noise.roughness),
        "flip_rate": boot.mean(noise.flip_rate),
        "flips": boot.mean(noise.flips),
        "lost_step": boot.mean(lost),  # over the rollouts that lose their starting class
        "never_lost": float(np.mean(np.isnan(lost))),
        "start_entropy": boot.mean(noise.entropy[:, 0]),
        "entropy_mean": noise.entropy.mean(0).tolist(),
        "entropy": noise.entropy.tolist(),
        "lost_steps": [None if np.isnan(v) else int(v) for v in lost],
    }


def preference_summary(pref: ClassPreference, categories: Sequence[str]) -> dict:
    """JSON-able class preference: counts by category name, entropy, largest share, preferred class."""
    return {"counts": {c: int(n) for c, n in zip(categories, pref.counts)},
            "entropy": pref.entropy, "largest_share": pref.largest_share,
            "preferred": categories[pref.preferred]}


# --- every measure for every model ---------------------------------------------------------------


def measure(models: Sequence[ScoredModel], core, samples: Samples, boot: Bootstrap = Bootstrap(), *,
            tick: Callable[[int], None] | None = None) -> list[dict]:
    """Every measure of the comparison for every model, on the same ``samples`` (one dict per model).

    Keys per model: ``false_positive`` / ``true_positive`` (entropy, top_prob, accuracy with
    intervals), ``gap`` (FP - TP entropy, Section 3.4.8), ``noise`` (rollouts, Section 3.2.1),
    ``class_preference`` (Fig. H.1) and ``image_sets`` (user folders).
    """
    check(len(models) > 0, "compare needs at least one model")
    baseline_image = core.render(samples.baseline_state[None])[0]
    for model in models:
        model.reset(samples.baseline_state, baseline_image)
    random_scores = score_states(models, core, samples.random_states, tick=tick)
    true_scores = score_states(models, core, samples.true_states, tick=tick)
    rollout_scores = score_states(models, core, samples.rollout_states, tick=tick)
    set_scores = [score_images(models, s.images) for s in samples.image_sets]

    results = []
    for m, model in enumerate(models):
        cats = list(model.categories)
        fp_probs, tp_probs = random_scores[m]["probs"], true_scores[m]["probs"]
        labels = label_indices(samples.true_names, cats)
        entry = {
            "label": model.label,
            "categories": cats,
            "false_positive": set_summary(fp_probs, None, boot),
            "true_positive": set_summary(tp_probs, labels, boot),
            "gap": boot.gap(normalized_entropy(fp_probs), normalized_entropy(tp_probs)),
            "noise": noise_summary(rollout_noise(rollout_scores[m]["probs"]), boot),
            "class_preference": preference_summary(class_preference(fp_probs.argmax(-1), len(cats)), cats),
            "image_sets": {},
        }
        for s, scores in zip(samples.image_sets, set_scores):
            probs = scores[m]["probs"]
            lab = label_indices(s.names, cats) if s.kind == "true_positive" else None
            entry["image_sets"][s.name] = {"kind": s.kind, **set_summary(probs, lab, boot)}
            if s.kind == "adversarial":
                entry["image_sets"][s.name]["gap"] = boot.gap(normalized_entropy(probs),
                                                              normalized_entropy(tp_probs))
        results.append(entry)
    return results
