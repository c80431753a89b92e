"""The Scorer protocol: what a reward model offers the rewards and the planner.

A scorer maps rendered observations ``uint8 [N, h, w, 3]`` to class logits ``float32 [N, C]`` over
its ``categories``. Scorers that embed images and texts into one space (CLIP) also offer
``embed_images`` and ``embed_texts`` (unit-norm rows), which the regularized semantics reward
(2.22)-(2.24) needs. ``meta`` is the checkpoint metadata (see :mod:`flatplay.scorers.checkpoint`):
architecture, categories, the render/grid spec the model was trained on, normalisation and the
training config. Scorers are made by :func:`flatplay.scorers.load_scorer` only.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Scorer(Protocol):
    categories: list[str]
    input_size: tuple[int, int]  # (h, w) the model sees
    meta: dict[str, Any]

    def logits(self, images: np.ndarray) -> np.ndarray:
        """``uint8 [N, h, w, 3]`` -> ``float32 [N, C]`` logits over ``categories``."""
        ...


@runtime_checkable
class EmbeddingScorer(Scorer, Protocol):
    logit_scale: float  # the model's own inverse temperature (100 for CLIP: tau = 0.01)

    def embed_images(self, images: np.ndarray) -> np.ndarray:
        """``uint8 [N, h, w, 3]`` -> unit-norm ``float32 [N, E]``."""
        ...

    def embed_texts(self, texts: list[str]) -> np.ndarray:
        """Prompts -> unit-norm ``float32 [T, E]`` (cached per prompt)."""
        ...


def state_reader(scorer: Any, core: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """``scorer.state_logits(core)`` (``states [N, D] -> logits``, equal to ``logits(core.render(states))``
    but drawing nothing) where the scorer offers it for ``core``, else None (score renders)."""
    make = getattr(scorer, "state_logits", None)
    return make(core) if callable(make) else None


def states_logits(scorer: Any, core: Any, states: np.ndarray, chunk: int = 512) -> np.ndarray:
    """``float32 [N, C]`` logits of ``states`` of ``core``: through :func:`state_reader` where the
    scorer reads states, else of the renders, ``chunk`` states at a time."""
    from flatplay.data.arrangements import render_in_chunks  # not at the top: this module stays light

    states = np.asarray(states, dtype=np.float64)
    read = state_reader(scorer, core)
    if read is not None:
        return np.asarray(read(states))
    return np.concatenate([np.asarray(scorer.logits(images)) for images in render_in_chunks(core, states, chunk)])
