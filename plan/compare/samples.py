"""What every model is scored on: random arrangements, true creations, random rollouts, image sets.

* random arrangements (false positives, Section 3.2.2): states from the environment's reset
  distribution;
* true creations (true positives): what the env core says a creation is (``core.true_creations``:
  held-out registered digits on ShapeGridWorld, library figures on Tangram);
* random rollouts (Section 3.2.1, Fig. 3.4): from each of the first true creations, one randomly
  chosen object moves by a random action per step (``core.focus`` puts it in focus);
* user image folders (Section 3.4.8): true positives (class from the folder) or adversarial images.

Everything is drawn from one seed, so two comparisons with the same seed see the same states.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from flatplay.envs import make_core
from flatplay.errors import FlatplayError, check, check_input
from flatplay.images import read_image


@dataclasses.dataclass
class ImageSet:
    """User images (Section 3.4.8): ``kind`` "true_positive" (``names`` = class per image) or
    "adversarial" (false positives collected from runs; ``names`` unused)."""

    name: str
    kind: str
    images: np.ndarray
    names: list[str | None]


@dataclasses.dataclass
class Samples:
    """Everything every model is scored on.

    ``random_states [F, D]`` random arrangements from the reset distribution (false positives);
    ``true_states [S, D]`` with ``true_names`` the true creations; ``rollout_states [R, T+1, D]``
    random rollouts from true creations (step 0 the creation itself); ``baseline_state [D]`` the
    episode start used as image baseline of (2.22).
    """

    random_states: np.ndarray
    true_states: np.ndarray
    true_names: list[str]
    rollout_states: np.ndarray
    rollout_names: list[str]
    baseline_state: np.ndarray
    image_sets: list[ImageSet] = dataclasses.field(default_factory=list)


# upper bounds of the sample counts (each sample is rendered and scored by every model; far above the
# thesis' hundreds, far below what would exhaust memory)
SAMPLE_LIMITS = {"n_random": 100_000, "n_true": 100_000, "n_rollouts": 10_000, "rollout_steps": 10_000}
MAX_ROLLOUT_STATES = 1_000_000


@dataclasses.dataclass(frozen=True)
class SampleSettings:
    """How many samples of each kind (config section ``samples``; the same for every model).

    ``n_random`` random arrangements (false positives), ``n_true`` true creations, ``n_rollouts``
    random rollouts of ``rollout_steps`` steps each from the first true creations (Fig. 3.4).
    ``source``/``val_fraction``/``split_seed``/``threshold_ratio``/``skeletonize`` tell an env whose
    true creations are registered images which ones to take: the held-out part of
    :func:`flatplay.data.splits.split_indices`, exactly as training split them.
    ``rollout_env`` overrides env parameters for the rollouts only (default
    :data:`ROLLOUT_ENV`: one object, one cell per step, as in Fig. 3.4).
    """

    n_random: int = 200
    n_true: int = 100
    n_rollouts: int = 10
    rollout_steps: int = 100
    source: str = "digits"
    val_fraction: float = 0.2
    split_seed: int = 0
    threshold_ratio: float = 0.0
    skeletonize: bool = False
    rollout_env: dict | None = None

    def __post_init__(self):
        for name, high in SAMPLE_LIMITS.items():
            value = getattr(self, name)
            check(isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= high,
                  f"samples.{name} must be an integer in [1, {high}], got {value!r}")
        check(self.n_rollouts * self.rollout_steps <= MAX_ROLLOUT_STATES,
              f"samples.n_rollouts * samples.rollout_steps must be <= {MAX_ROLLOUT_STATES}, got "
              f"{self.n_rollouts} * {self.rollout_steps}")
        check(isinstance(self.val_fraction, (int, float)) and 0.0 < self.val_fraction < 1.0,
              f"samples.val_fraction must lie in (0, 1), got {self.val_fraction!r}")
        check(isinstance(self.split_seed, int) and self.split_seed >= 0,
              f"samples.split_seed must be an integer >= 0, got {self.split_seed!r}")
        check(isinstance(self.threshold_ratio, (int, float)) and 0.0 <= self.threshold_ratio < 1.0,
              f"samples.threshold_ratio must lie in [0, 1), got {self.threshold_ratio!r}")
        check(self.rollout_env is None or isinstance(self.rollout_env, dict),
              f"samples.rollout_env must be a mapping of env parameters or null, got {self.rollout_env!r}")

    def held_out(self) -> dict:
        """The options that pick held-out registered images (``core.true_creations`` keywords)."""
        return {"source": self.source, "val_fraction": self.val_fraction, "split_seed": self.split_seed,
                "threshold_ratio": self.threshold_ratio, "skeletonize": self.skeletonize}


# Rollouts perturb a creation one object and one small step at a time (Fig. 3.4: "pixel by pixel").
# An env missing here keeps its own parameters for the rollouts.
ROLLOUT_ENV = {
    "shapegrid": {"persistency": 1, "selection": "round_robin", "step_x": 1, "step_y": 1, "control": "all"},
}


def rollout_core(core, overrides: dict | None = None):
    """``core`` with the rollout parameters (``overrides``, default :data:`ROLLOUT_ENV`); the state
    layout is unchanged, so rollout states render with ``core`` itself."""
    overrides = ROLLOUT_ENV.get(core.name, {}) if overrides is None else overrides
    if not overrides:
        return core
    out = make_core(core.name, **{**core.params_dict(), **overrides})
    check(out.state_dim == core.state_dim, "samples.rollout_env must not change the state layout")
    return out


def random_rollouts(core, starts: np.ndarray, steps: int, rng: np.random.Generator,
                    max_tries: int = 16) -> np.ndarray:
    """Random rollouts of Fig. 3.4: from each start ``[S, D]`` move one randomly chosen object
    (``core.focus``) per step by a random action; a move that is rejected or leaves the image
    unchanged (same ``core.key``) is redrawn (up to ``max_tries`` times, then the state stays).
    Returns ``[S, steps + 1, D]`` with step 0 the start."""
    starts = np.asarray(starts, dtype=np.float64)
    check(steps >= 1, f"rollouts.steps must be >= 1, got {steps}")
    n_obj = int(core.n_objects)
    out = np.empty((starts.shape[0], steps + 1, starts.shape[1]))
    out[:, 0] = cur = starts.copy()
    for t in range(steps):
        nxt = cur.copy()
        pending = np.ones(len(cur), dtype=bool)
        for _ in range(max_tries):
            idx = np.flatnonzero(pending)
            if idx.size == 0:
                break
            trial = core.focus(cur[idx], rng.integers(0, n_obj, idx.size))
            actions = rng.uniform(-1.0, 1.0, (idx.size, core.action_dim))
            new, valid = core.step(trial, actions)
            moved = np.asarray(valid, dtype=bool) & (core.key(new) != core.key(trial))
            nxt[idx[moved]] = new[moved]
            pending[idx[moved]] = False
        out[:, t + 1] = cur = nxt
    return out


def make_samples(core, settings: SampleSettings, seed: int,
                 image_sets: Sequence[ImageSet] = ()) -> Samples:
    """The samples every model is scored on, drawn from ``seed`` alone (streams: reset, creations,
    rollouts, baseline), so two comparisons with the same seed see the same states."""
    rng_random, rng_true, rng_roll, rng_base = (np.random.default_rng([seed, k]) for k in range(4))
    random_states = core.reset(rng_random, settings.n_random)
    true_states, names = core.true_creations(rng_true, settings.n_true, split="heldout",
                                             **settings.held_out())
    true_states = np.asarray(true_states, dtype=np.float64)
    n_roll = min(settings.n_rollouts, len(true_states))
    rollouts = random_rollouts(rollout_core(core, settings.rollout_env), true_states[:n_roll],
                               settings.rollout_steps, rng_roll)
    return Samples(random_states=random_states, true_states=true_states, true_names=list(names),
                   rollout_states=rollouts, rollout_names=list(names[:n_roll]),
                   baseline_state=core.reset(rng_base, 1)[0], image_sets=list(image_sets))


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp")


def load_image_folder(path: str | Path, kind: str, size: tuple[int, int], name: str | None = None,
                      label: str | None = None) -> ImageSet:
    """Images of a user folder as an :class:`ImageSet`: each file read by
    :func:`flatplay.images.read_image` (RGB; alpha composited on white) and resized to
    ``size = (h, w)`` (area interpolation).

    True positives take their class from ``label``, else from the name of the sub-folder holding
    each image (``folder/house/1.png``), else from the file name before the first ``_`` or ``-``.
    """
    check(kind in ("true_positive", "adversarial"),
          f"image set kind must be 'true_positive' or 'adversarial', got {kind!r}")
    root = Path(path)
    check_input(root, "image folder", "folder")
    files = sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    check(len(files) > 0, f"image folder {str(root)!r} holds no images ({', '.join(IMAGE_SUFFIXES)})",
          FlatplayError)
    images, names = [], []
    for f in files:
        img = read_image(f, "rgb", what="image_sets")
        images.append(cv2.resize(img, (size[1], size[0]), interpolation=cv2.INTER_AREA))
        if label is not None:
            names.append(label)
        elif f.parent != root:
            names.append(f.parent.name)
        else:
            names.append(f.stem.replace("-", "_").split("_")[0])
    return ImageSet(name=name or root.name, kind=kind, images=np.stack(images), names=names)
