"""The semantics-entropy reward (2.5) and its baseline-regularized form (2.22)-(2.24) (Table C.1).

The reward of an observation is the negative entropy of the model's distribution over the creative
possibilities (categories): ``R = -H(p(c | o; tau))`` (2.5), divided by ``log(n_c)`` when
``normalize`` (Section 2.3.4), so it lies in ``[-1, 0]`` and is 0 for a certain prediction.

Two kinds of scorer (see :mod:`flatplay.scorers.base`):

* An **embedding scorer** (CLIP: ``embed_images``, ``embed_texts``, ``logit_scale``). The prompts are
  ``"{prefix}{category}{suffix}{post_suffix}"`` (without ``categories`` the scorer's own categories,
  prefix and suffix, as set by ``load_scorer``, are used). The regularized similarity (2.22) is

      Lambda(i, l) = S_c((1 - beta_i) Psi_I(i) - beta_i Psi_I(i_b),  (1 - alpha_l) Psi_L(l) - alpha_l Psi_L(l_b))

  with ``S_c`` the cosine similarity, and ``P(c_k | o) = softmax_k(Lambda(o, c_k) / tau)`` (2.23).
  ``alpha_l = beta_i = 0`` is plain CLIP zero-shot classification at temperature ``tau`` (2.5).
  The text baseline ``l_b`` is one text for all categories (default "A white canvas", Table C.1) or,
  with ``baseline_mode="negation"``, the negation ``"not " + prompt`` of each prompt (Section 3.4.5;
  Baumli et al. 2023). The image baseline ``i_b`` is the episode's initial observation given to
  :meth:`SemanticsReward.reset` (``image_baseline=None``) or a fixed image (array or path).
  If a regularized vector is exactly zero (e.g. ``beta_i = 0.5`` and the image equals the baseline)
  its cosine similarity is taken as 0, i.e. the distribution is uniform.

* A **classifier** (flatnet: ``logits`` only, fixed classes): ``P = softmax(logits / tau)`` over the
  chosen categories (default all of ``scorer.categories``; a subset by name is allowed, the softmax
  then runs over the subset). Prompts, baselines, ``alpha_l``/``beta_i`` and redundant labels do not
  apply and are refused.

States instead of images (issue 15): :meth:`SemanticsReward.bind` tells the term which env core
it scores; a classifier whose scorer can read its input from that core's states
(``scorer.state_logits(core)``, a flatnet on the ShapeGridWorld grid: the cells are the pixels)
then needs no images (``needs_images`` is False) and ``evaluate(states, None)`` gives bit for bit
what the renders of the states would give. CLIP and the shear image operation keep rendering.

Temperature: ``tau=None`` means 0.01 for embedding scorers (CLIP's learned logit scale 100; Section
3.4.3) and 1.0 for classifiers (their logits were trained at temperature 1); ``tau="model"`` means
``1 / scorer.logit_scale``.

Post-suffix (Section 3.4.6; Roth et al. 2023): ``"none"``, ``"shared"`` (one random string appended
to every prompt) or ``"per_category"`` (a random string per prompt); drawn from ``seed``.

Image operation (Section 3.4.10): ``image_operation="shear"`` shears every image (observations and
the image baseline) horizontally by ``shear`` (``x' = x + shear * (y - h/2)``) before scoring, the
borders replicating the edge pixels (the canvas colour).

Redundant labels (thesis future work, Section "Limitations and Future Work"): ``redundant_labels=R``
adds R nonsense words (seeded random strings, formatted like the prompts) to the softmax; the entropy
is taken over the main categories only. Plainly renormalising the main probabilities would undo the
redundant labels exactly (softmax restricted to a subset is the softmax of the subset's logits), so
the probability mass ``r`` that went to the nonsense labels is spread evenly over the main
categories: ``q_k = p_k + r / n_c`` (which sums to 1). Mass drawn by nonsense thus counts as "no
information", raising the entropy of images that match nonsense as well as any category.
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np

from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.images import read_image
from flatplay.rewards.entropy import entropy, log_softmax
from flatplay.scorers.base import state_reader

DEFAULT_BASELINE = "A white canvas"  # Table C.1
CLIP_TAU = 0.01  # Section 3.4.3: CLIP's logit scale 100
CLASSIFIER_TAU = 1.0
POST_SUFFIX_MODES = ("none", "shared", "per_category")
BASELINE_MODES = ("text", "negation")
IMAGE_OPERATIONS = (None, "shear")
_RANDOM_CHARS = np.array(list("abcdefghijklmnopqrstuvwxyz0123456789"))
_POST_SUFFIX_LENGTH = 8
_NONSENSE_LENGTH = 7
_CLASSIFIER_ONLY = "flatnet scorers have fixed classes; alpha_l/beta_i/prompts apply to CLIP only"


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_embedding_scorer(scorer: Any) -> bool:
    """Whether ``scorer`` embeds images and texts (CLIP) rather than only giving logits."""
    return all(hasattr(scorer, a) for a in ("embed_images", "embed_texts", "logit_scale"))


def random_string(rng: np.random.Generator, length: int) -> str:
    """A random lowercase-alphanumeric string (post-suffixes and nonsense labels)."""
    return "".join(rng.choice(_RANDOM_CHARS, size=length))


def make_prompts(categories: Sequence[str], prefix: str = "", suffix: str = "",
                 post_suffix: str = "none", redundant_labels: int = 0,
                 rng: np.random.Generator | None = None) -> list[str]:
    """The prompt set: ``"{prefix}{c}{suffix}{post}"`` for the categories, then the nonsense labels.

    ``post`` is ``""`` (``"none"``), one space-led random string for all (``"shared"``), or one per
    prompt (``"per_category"``), drawn from ``rng`` (Section 3.4.6).
    """
    check(post_suffix in POST_SUFFIX_MODES,
          f"semantics: post_suffix must be one of {POST_SUFFIX_MODES}, got {post_suffix!r}")
    rng = np.random.default_rng(0) if rng is None else rng
    labels = list(categories) + [random_string(rng, _NONSENSE_LENGTH) for _ in range(redundant_labels)]
    if post_suffix == "none":
        posts = [""] * len(labels)
    elif post_suffix == "shared":
        posts = [" " + random_string(rng, _POST_SUFFIX_LENGTH)] * len(labels)
    else:
        posts = [" " + random_string(rng, _POST_SUFFIX_LENGTH) for _ in labels]
    return [f"{prefix}{c}{suffix}{p}" for c, p in zip(labels, posts)]


def shear_images(images: np.ndarray, shear: float) -> np.ndarray:
    """Shear ``uint8 [N, h, w, 3]`` images horizontally about their centre row (Section 3.4.10)."""
    images = np.asarray(images)
    h, w = images.shape[-3:-1]
    m = np.array([[1.0, shear, -shear * h / 2.0], [0.0, 1.0, 0.0]])
    out = np.empty_like(images)
    for k, img in enumerate(images.reshape((-1,) + images.shape[-3:])):
        out.reshape((-1,) + images.shape[-3:])[k] = cv2.warpAffine(
            np.ascontiguousarray(img), m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out


def load_image(image: Any) -> np.ndarray:
    """An image baseline as ``uint8 [h, w, 3]`` from an array or a file path.

    Files are read by :func:`flatplay.images.read_image` (alpha composited on white, 16-bit scaled
    by 65535); arrays keep their first three channels.
    """
    if isinstance(image, (str, Path)):
        return read_image(image, "rgb", what="semantics: image_baseline")
    a = np.asarray(image)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    check(a.ndim == 3 and a.shape[-1] in (3, 4),
          f"semantics: image_baseline must be an image [h, w, 3], got shape {a.shape}")
    if a.dtype != np.uint8:
        a = np.clip(np.round(a * 255.0 if a.max() <= 1.0 else a), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(a[..., :3])


def cosine_similarity(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``S_c`` between the rows of ``a [N, E]`` and ``b [K, E]`` -> ``[N, K]`` in float64 (0 for a zero row)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    a = np.divide(a, na, out=np.zeros_like(a), where=na > 0)
    b = np.divide(b, nb, out=np.zeros_like(b), where=nb > 0)
    return a @ b.T


# temperatures outside these make logits / tau overflow (NaN probabilities) or flat to float precision
MIN_TAU, MAX_TAU = 1e-6, 1e6

class SemanticsReward:
    """The (regularized) semantics-entropy reward (2.5), (2.22)-(2.24) as a reward term.

    ``evaluate(states, images)`` returns ``reward [N]`` (float64, ``-H``, normalised by ``log n_c``
    when ``normalize``), ``probs [N, C]`` (the distribution whose entropy is taken), ``entropy [N]``,
    ``top_class [N]`` (int index into :attr:`categories`), ``top_prob [N]`` and ``logits [N, K]`` (the
    similarities (2.22), or the classifier's logits, before the temperature). Parameters: see the
    module docstring and Table C.1.
    """

    name = "semantics"

    def __init__(
        self,
        scorer: Any,
        categories: Sequence[str] | None = None,
        prefix: str = "",
        suffix: str = "",
        post_suffix: str = "none",
        baseline: str = DEFAULT_BASELINE,
        baseline_mode: str = "text",
        image_baseline: Any = None,
        alpha_l: float = 0.0,
        beta_i: float = 0.0,
        tau: float | str | None = None,
        normalize: bool = True,
        image_operation: str | None = None,
        shear: float = 0.1,
        redundant_labels: int = 0,
        seed: int = 0,
    ):
        self.scorer = scorer
        self.embedding = is_embedding_scorer(scorer)
        self.normalize = bool(normalize)
        for name, v in (("alpha_l", alpha_l), ("beta_i", beta_i)):
            check(_is_real(v) and 0.0 <= v <= 0.5,
                  f"semantics: {name} must lie in [0, 0.5], got {v!r}")
        self.alpha_l, self.beta_i = float(alpha_l), float(beta_i)
        check(post_suffix in POST_SUFFIX_MODES,
              f"semantics: post_suffix must be one of {POST_SUFFIX_MODES}, got {post_suffix!r}")
        check(baseline_mode in BASELINE_MODES,
              f"semantics: baseline_mode must be one of {BASELINE_MODES}, got {baseline_mode!r}")
        check(image_operation in IMAGE_OPERATIONS,
              f"semantics: image_operation must be one of {IMAGE_OPERATIONS}, got {image_operation!r}")
        check(_is_real(shear) and np.isfinite(shear),
              f"semantics: shear must be a finite number, got {shear!r}")
        check(isinstance(redundant_labels, (int, np.integer)) and redundant_labels >= 0,
              f"semantics: redundant_labels must be a non-negative integer, got {redundant_labels!r}")
        self.image_operation, self.shear = image_operation, float(shear)
        self.redundant_labels = int(redundant_labels)
        self.tau = self._resolve_tau(tau)
        self._image_baseline_embedding: np.ndarray | None = None
        self._state_logits: Any = None  # states -> logits, set by bind() when the scorer reads states
        self._dedupe_images = True  # bind(core) turns the scorer's duplicate search off (states are deduped)

        if self.embedding:
            self._init_embedding(categories, prefix, suffix, post_suffix, baseline, baseline_mode,
                                 image_baseline, seed)
        else:
            self._init_classifier(categories, prefix, suffix, post_suffix, baseline, baseline_mode,
                                  image_baseline)

    # --- construction ----------------------------------------------------------------------------
    def _resolve_tau(self, tau: Any) -> float:
        if tau is None:
            return CLIP_TAU if self.embedding else CLASSIFIER_TAU
        if tau == "model":
            check(self.embedding, "semantics: tau='model' needs a CLIP scorer with a logit_scale")
            return 1.0 / float(self.scorer.logit_scale)
        ok = _is_real(tau) and np.isfinite(tau) and MIN_TAU <= tau <= MAX_TAU
        check(ok, f"semantics: tau must be a number in [{MIN_TAU:g}, {MAX_TAU:g}], 'model' or None, got {tau!r}")
        return float(tau)

    def _check_categories(self, categories: Sequence[str]) -> list[str]:
        if isinstance(categories, str):
            raise ConfigError("semantics: categories must be a list of names, not one string")
        categories = [str(c) for c in categories]
        check(len(categories) >= 1, "semantics: categories must not be empty")
        check(len(set(categories)) == len(categories), f"semantics: categories has duplicates: {categories}")
        return categories

    def _init_classifier(self, categories, prefix, suffix, post_suffix, baseline, baseline_mode,
                         image_baseline) -> None:
        clip_only = {"alpha_l": self.alpha_l != 0.0, "beta_i": self.beta_i != 0.0, "prefix": bool(prefix),
                     "suffix": bool(suffix), "post_suffix": post_suffix != "none",
                     "baseline": baseline != DEFAULT_BASELINE, "baseline_mode": baseline_mode != "text",
                     "image_baseline": image_baseline is not None,
                     "redundant_labels": self.redundant_labels > 0}
        given = [k for k, v in clip_only.items() if v]
        check(not given, f"semantics: {_CLASSIFIER_ONLY} (got {', '.join(given)})")
        known = [str(c) for c in self.scorer.categories]
        self.categories = self._check_categories(known if categories is None else categories)
        missing = [c for c in self.categories if c not in known]
        check(not missing, f"semantics: categories {missing} are not classes of the scorer (it has {known})")
        self._class_index = np.array([known.index(c) for c in self.categories])
        self.prompts: list[str] = []

    def _init_embedding(self, categories, prefix, suffix, post_suffix, baseline, baseline_mode,
                        image_baseline, seed) -> None:
        if categories is None:  # inherit the scorer's prompts (e.g. a fine-tuned CLIP's own)
            categories = list(getattr(self.scorer, "categories", None) or [])
            check(len(categories) > 0, "semantics: categories are required for a CLIP scorer")
            if not prefix and not suffix:
                prefix, suffix = getattr(self.scorer, "prefix", ""), getattr(self.scorer, "suffix", "")
        self.categories = self._check_categories(categories)
        rng = np.random.default_rng(seed)
        self.prompts = make_prompts(self.categories, prefix, suffix, post_suffix,
                                    self.redundant_labels, rng)
        self.baseline_mode = baseline_mode
        if baseline_mode == "text":
            self.baseline_prompts = [str(baseline)]
        else:
            self.baseline_prompts = ["not " + p for p in self.prompts]
        # text side of (2.22), computed once per prompt set: (1 - alpha_l) Psi_L(l) - alpha_l Psi_L(l_b)
        text = np.asarray(self.scorer.embed_texts(self.prompts), dtype=np.float64)
        if self.alpha_l > 0:
            base = np.asarray(self.scorer.embed_texts(self.baseline_prompts), dtype=np.float64)
            text = (1.0 - self.alpha_l) * text - self.alpha_l * base
        self._text = text
        self._fixed_image_baseline = image_baseline is not None
        if self._fixed_image_baseline and self.beta_i > 0:
            self._image_baseline_embedding = self._embed(load_image(image_baseline)[None])[0]

    # --- the env it scores ------------------------------------------------------------------------
    def bind(self, core: Any | None) -> None:
        """Score states of ``core`` (called once by :class:`flatplay.rewards.total.TotalReward`).

        A classifier whose scorer offers ``state_logits(core)`` (a function ``states -> logits``
        equal to ``logits(core.render(states))`` that draws nothing) then scores states directly
        and :attr:`needs_images` turns False; CLIP scorers and ``image_operation`` keep images.
        Once bound, an embedding scorer is not asked to search its images for duplicates again
        (``embed_images(..., dedupe=False)``): TotalReward scores distinct states only. ``core=None``:
        back to scoring renders, with the scorer's own dedupe."""
        self._state_logits = None
        self._dedupe_images = core is None
        if core is None or self.embedding or self.image_operation is not None:
            return
        self._state_logits = state_reader(self.scorer, core)

    @property
    def chunk_size(self) -> int | None:
        """Images per call that keep the scorer's device busy (the scorer's ``chunk_size``, else its
        ``batch_size``): :class:`~flatplay.rewards.total.TotalReward` renders in chunks of it."""
        return getattr(self.scorer, "chunk_size", None) or getattr(self.scorer, "batch_size", None)

    @property
    def needs_images(self) -> bool:
        """Whether :meth:`evaluate` needs the renders (False once :meth:`bind` found a state path)."""
        return self._state_logits is None

    # --- episode ---------------------------------------------------------------------------------
    def reset(self, initial_state: np.ndarray | None = None, initial_image: np.ndarray | None = None) -> None:
        """Start an episode: with ``beta_i > 0`` and no fixed ``image_baseline``, the initial
        observation becomes the image baseline ``i_b`` of (2.22) (embedded once here)."""
        if self.embedding and self.beta_i > 0 and not self._fixed_image_baseline:
            check(initial_image is not None,
                  "semantics: beta_i > 0 with image_baseline=None needs reset() with the initial image",
                  FlatplayError)
            self._image_baseline_embedding = self._embed(load_image(initial_image)[None])[0]

    # --- scoring ---------------------------------------------------------------------------------
    def _prepare(self, images: np.ndarray) -> np.ndarray:
        images = np.asarray(images)
        check(images.ndim == 4 and images.shape[-1] == 3 and images.dtype == np.uint8,
              f"semantics: images must be uint8 [N, h, w, 3], got {images.dtype} {images.shape}")
        if self.image_operation == "shear":
            images = shear_images(images, self.shear)
        return images

    def _embed(self, images: np.ndarray) -> np.ndarray:
        if self._dedupe_images or not getattr(self.scorer, "dedupes_images", False):
            return np.asarray(self.scorer.embed_images(self._prepare(images)), dtype=np.float64)
        return np.asarray(self.scorer.embed_images(self._prepare(images), dedupe=False), dtype=np.float64)

    def similarities(self, images: np.ndarray) -> np.ndarray:
        """The regularized similarity (2.22) ``Lambda [N, K]`` of every image and prompt."""
        check(self.embedding, "semantics: similarities need a CLIP scorer")
        emb = self._embed(images)
        if self.beta_i > 0:
            check(self._image_baseline_embedding is not None,
                  "semantics: beta_i > 0 needs an image baseline: call reset(initial_state, initial_image) "
                  "or pass image_baseline", FlatplayError)
            emb = (1.0 - self.beta_i) * emb - self.beta_i * self._image_baseline_embedding
        return cosine_similarity(emb, self._text)

    def evaluate(self, states: np.ndarray | None, images: np.ndarray | None) -> dict[str, np.ndarray]:
        """Reward and diagnostics for ``images uint8 [N, h, w, 3]``; ``images=None`` scores
        ``states [N, D]`` directly (only after :meth:`bind` found a state path; the states are
        otherwise not used)."""
        n_c = len(self.categories)
        if images is None:
            check(self._state_logits is not None and states is not None,
                  "semantics: evaluate needs images, or states after bind(core) with a scorer that reads "
                  "that core's states", FlatplayError)
        if np.asarray(states if images is None else images).shape[:1] == (0,):
            return {"reward": np.zeros(0), "probs": np.zeros((0, n_c)), "entropy": np.zeros(0),
                    "top_class": np.zeros(0, dtype=np.int64), "top_prob": np.zeros(0),
                    "logits": np.zeros((0, n_c + self.redundant_labels))}
        if self.embedding:
            logits = self.similarities(images)
        else:
            raw = self._state_logits(states) if images is None else self.scorer.logits(self._prepare(images))
            logits = np.asarray(raw, dtype=np.float64)[:, self._class_index]
        probs = np.exp(log_softmax(logits, self.tau))  # (2.23)
        if self.redundant_labels:
            redundant_mass = probs[:, n_c:].sum(axis=1, keepdims=True)
            probs = probs[:, :n_c] + redundant_mass / n_c
        h = entropy(probs, normalize=self.normalize)
        top = np.argmax(probs, axis=1)
        return {"reward": -h, "probs": probs, "entropy": h, "top_class": top,
                "top_prob": probs[np.arange(len(top)), top], "logits": logits}

    def __call__(self, states: np.ndarray | None, images: np.ndarray | None) -> np.ndarray:
        """``-H`` (2.5)/(2.24), float64 ``[N]``."""
        return self.evaluate(states, images)["reward"]

    def diagnostics(self, out: dict[str, np.ndarray]) -> dict[str, Any]:
        """What a per-step record keeps of :meth:`evaluate`'s output ``out`` (per state): the
        normalised ``entropy``, the ``top_class`` by name and its ``top_prob``."""
        return {"entropy": out["entropy"], "top_class": [self.categories[k] for k in out["top_class"]],
                "top_prob": out["top_prob"]}
