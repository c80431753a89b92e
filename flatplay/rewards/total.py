"""The complete intrinsic reward (2.29) of a state: the one place where reward terms are summed.

``R(s, t) = sum_k lambda_k(t) R_k(s)``, e.g. ``R_semantics + lambda R_RaIR`` (+ closeness (3.1)), each
term's reward scale of Tables C.1-C.3 being its weight ``lambda_k``; a weight is a constant or
follows a schedule over env steps ``t`` (Chapter 4: raise the RaIR weight over time).

:class:`TotalReward` is what free play scores states with, both for the planner's costs (2.32)-(2.34)
and for the per-step record of the real state:

* identical states (by ``core.key``: rejected moves, repeated cells) are scored once
  (:func:`flatplay.envs.core.unique_states`), and with ``cache`` a state scored before is not
  scored again (:meth:`TotalReward.parts`);
* only states that must be scored are rendered, and only if some term needs images; a term with
  ``bind(core)`` is told the core first, so it can score states directly where its model reads
  them without a render (a flatnet on the ShapeGridWorld grid, :meth:`SemanticsReward.bind`);
* with ``overlap`` the work around the model hides behind it (:meth:`TotalReward._outputs`): the
  light terms (no reward model: RaIR, closeness) are computed by a worker thread while the model
  terms run, and, when an image term's model runs on an accelerator (``overlap="auto"``, the
  default) or always (``overlap=True``), the renders are drawn in chunks by a worker thread while
  the terms score the chunk before (the chunks are multiples of the scorer's batch, so every model
  call sees the batches it would see without overlap); the numbers are the same either way. On a
  CPU the model already uses every core and a Python render loop beside it only contends for them
  and for the GIL: drawing the Tangram renders ahead measured 0.94-0.98x there
  (``tests/bench/plan.py --paths new,serial,ahead``), so "auto" draws them in line (in the same
  chunks: progress within a call, bounded memory);
* :meth:`TotalReward.evaluate` gives the same sum with every term's diagnostics, through the same
  scoring code (:meth:`TotalReward.score`).

A reward term (docs/INTERFACES.md "Rewards") has ``needs_images``, ``reset(initial_state,
initial_image)`` and ``__call__(states [N, D], images uint8 [N, h, w, 3] | None) -> float64 [N]``.
Optional: ``evaluate(states, images) -> {"reward": [N], ...}`` (used instead of ``__call__`` when
present), ``diagnostics(out) -> {key: [N]}`` (what the per-step record keeps of ``evaluate``'s
output ``out``, e.g. entropy and top class) and ``reached(states) -> bool [N]`` (for a term that can
end an episode).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from flatplay.envs.core import unique_states
from flatplay.errors import ConfigError, FlatplayError, check


MIN_OVERLAP = 32  # fewer states than this are scored in the calling thread alone (no hand-over cost)


def _check_weight(name: str, weight: Any) -> float:
    ok = isinstance(weight, (int, float, np.number)) and not isinstance(weight, bool)
    check(ok and np.isfinite(weight), f"reward: weight of term {name!r} must be a finite number, got {weight!r}")
    return float(weight)


@dataclass(frozen=True)
class Weighted:
    """One term of (2.29) with its weight ``lambda(t)``: the constant ``weight``, or
    ``schedule(t)`` when a schedule (any ``t -> float``, e.g. :meth:`plan.config.Schedule.at`) is given."""

    term: Any
    weight: float = 1.0
    schedule: Callable[[int], float] | None = None

    def at(self, t: int) -> float:
        """``lambda`` at env step ``t``."""
        return float(self.schedule(t)) if self.schedule is not None else float(self.weight)


def weighted_sum(parts: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(2.29) ``sum_k w_k parts[:, k]``: ``parts [N, K]``, ``weights [K]`` -> ``[N]`` float64.

    Summed term by term in order (not as a matrix product), so that a state gets bit-for-bit the
    same total whether it is scored alone or in a batch."""
    parts = np.asarray(parts, dtype=np.float64)
    total = np.zeros(parts.shape[:-1])
    for k, w in enumerate(np.asarray(weights, dtype=np.float64)):
        total = total + w * parts[..., k]
    return total


class TotalReward:
    """(2.29) over named terms of one env core, with dedupe and an optional score cache.

    ``terms: {name: Weighted(term, weight, schedule)}`` (insertion order is the column order).

    * :meth:`parts` ``(states [N, D]) -> [N, K]``: unweighted term values, each distinct state
      scored once, cached across calls with ``cache``; counts ``n_evaluations`` (states asked for)
      and ``n_unique`` (states actually scored); ``timings`` splits seconds into ``render`` and one
      entry per term.
    * :meth:`total` ``(states, t) -> [N]``: (2.29) at env step ``t`` (what the planner's cost negates).
    * :meth:`evaluate` ``(states, t)``: the same sum with the parts, weights and diagnostics.

    ``overlap`` (``"auto"``, True or False): compute the light terms (those without a ``scorer``)
    in a worker thread while the model terms run, and draw the renders of chunk k+1 in a worker
    thread while the image terms score chunk k: with ``"auto"`` (the default) only when an image
    term's scorer runs on an accelerator (its ``device`` is not a CPU), with True always, with False
    nothing runs in the background (:attr:`render_ahead` says which); ``chunk``: states per render chunk (default: the
    largest ``chunk_size`` the image terms ask for, e.g. the scorer's batch,
    :attr:`SemanticsReward.chunk_size`, else 256). ``timings`` counts the seconds the calling
    thread spent on (or waited for) each stage, so they add up to at most the elapsed time;
    ``hidden`` the seconds of each stage done in the background while the model ran.
    ``state_paths=False`` tells the terms no core (``bind(None)``), so every model scores renders
    (the path before issue 15; benchmarks compare the two). ``progress``: None, or a callable
    ``(done, total)`` told after each chunk of images scored within one call (a progress bar that
    moves while a slow model works through a planning step; set by :class:`plan.freeplay.FreePlay`).
    """

    def __init__(self, core: Any, terms: Mapping[str, Weighted], cache: bool = False, *,
                 overlap: bool | str = "auto", chunk: int | None = None, state_paths: bool = True):
        check(isinstance(terms, Mapping) and len(terms) > 0,
              "reward: terms must be a non-empty mapping {name: Weighted(term, weight, schedule)}")
        for name, entry in terms.items():
            if not isinstance(entry, Weighted):
                raise ConfigError(f"reward: term {name!r} must be a Weighted(term, weight, schedule), got {entry!r}")
            check(callable(entry.term), f"reward: term {name!r} is not callable")
            if entry.schedule is None:
                _check_weight(name, entry.weight)
        check(overlap in (True, False, "auto"), f"reward: overlap must be true, false or 'auto', got {overlap!r}")
        check(chunk is None or (isinstance(chunk, int) and chunk >= 1),
              f"reward: chunk must be a positive number of states, got {chunk!r}")
        self.core = core
        self.weighted: dict[str, Weighted] = dict(terms)
        self.names = list(terms)
        self.terms: dict[str, Any] = {name: w.term for name, w in terms.items()}
        for term in self.terms.values():
            if callable(getattr(term, "bind", None)):
                term.bind(core if state_paths else None)
        self.image_terms = [name for name in self.names if getattr(self.terms[name], "needs_images", False)]
        self.needs_images = bool(self.image_terms)
        # model terms (a reward model or images) run in the calling thread; light terms beside them
        self.model_terms = [name for name in self.names
                            if name in self.image_terms or getattr(self.terms[name], "scorer", None) is not None]
        self.light_terms = [name for name in self.names if name not in self.model_terms]
        asked = [getattr(self.terms[name], "chunk_size", None) for name in self.image_terms]
        self.chunk = chunk or max([int(c) for c in asked if c], default=256)
        self.overlap = overlap is not False and bool(self.model_terms)
        self.render_ahead = self.overlap and (overlap is True or any(
            _on_accelerator(self.terms[name]) for name in self.image_terms))
        self._pool = ThreadPoolExecutor(2, thread_name_prefix="flatplay-reward") if self.overlap else None
        self.cache_enabled = bool(cache)
        self.cache: dict[bytes, np.ndarray] = {}
        self._order: list[bytes] = []  # the cache's keys in insertion order (cache_arrays slices it)
        self.progress: Callable[[int, int], None] | None = None
        self.reset_counters()

    # episode ---------------------------------------------------------------------------------------
    def reset(self, initial_state: np.ndarray) -> None:
        """Start an episode: every term gets the initial state and its render (episode baselines,
        e.g. the image baseline of (2.22)); the cache is emptied."""
        initial_state = np.asarray(initial_state, dtype=np.float64)
        image = self.core.render(initial_state[None])[0]
        for term in self.terms.values():
            term.reset(initial_state, image)
        self.cache.clear()
        self._order = []

    def reset_counters(self) -> None:
        self.n_evaluations = 0
        self.n_unique = 0
        self.timings = {"render": 0.0, **{name: 0.0 for name in self.names}}
        self.hidden = {"render": 0.0, **{name: 0.0 for name in self.names}}

    def weights_at(self, t: int) -> np.ndarray:
        """``[K]``: every term's ``lambda`` at env step ``t``."""
        return np.array([self.weighted[name].at(t) for name in self.names])

    # scoring ---------------------------------------------------------------------------------------
    def _evaluate(self, name: str, states: np.ndarray, images: np.ndarray | None) -> dict[str, Any]:
        out, seconds = self._timed_evaluate(name, states, images)
        self.timings[name] += seconds
        return out

    def _timed_evaluate(self, name: str, states: np.ndarray,
                        images: np.ndarray | None) -> tuple[dict[str, Any], float]:
        term = self.terms[name]
        t0 = time.perf_counter()
        out = term.evaluate(states, images) if hasattr(term, "evaluate") else {"reward": term(states, images)}
        return out, time.perf_counter() - t0

    def _render(self, states: np.ndarray) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        images = self.core.render(states)
        return images, time.perf_counter() - t0

    def _collect(self, stage: str, future: Any) -> Any:
        """The result of a background job ``(value, seconds)``: the wait counts in ``timings``, the
        rest of its seconds in ``hidden``."""
        t0 = time.perf_counter()
        value, seconds = future.result()
        waited = time.perf_counter() - t0
        self.timings[stage] += waited
        self.hidden[stage] += max(seconds - waited, 0.0)
        return value

    def _image_outputs(self, states: np.ndarray) -> dict[str, dict[str, Any]]:
        """Render and score ``states`` for the terms that need images, in chunks of :attr:`chunk`
        (bounded memory, and ``progress`` is told after each chunk); with :attr:`render_ahead`
        chunk k+1 is drawn by a worker thread while the terms score chunk k. The outputs are
        concatenated chunk by chunk (every value of an ``evaluate`` output must then be per state:
        an array or a list of length ``len(chunk)``)."""
        n = len(states)
        if not self.overlap or n <= self.chunk:
            images, seconds = self._render(states)
            self.timings["render"] += seconds
            return {name: self._evaluate(name, states, images) for name in self.image_terms}
        bounds = [(a, min(a + self.chunk, n)) for a in range(0, n, self.chunk)]
        pending = self._pool.submit(self._render, states[:bounds[0][1]]) if self.render_ahead else None
        parts: dict[str, list[dict[str, Any]]] = {name: [] for name in self.image_terms}
        for k, (a, b) in enumerate(bounds):
            if self.render_ahead:
                images = self._collect("render", pending)
                if k + 1 < len(bounds):  # the next chunk is drawn while this one is scored
                    pending = self._pool.submit(self._render, states[b:bounds[k + 1][1]])
            else:
                images, seconds = self._render(states[a:b])
                self.timings["render"] += seconds
            for name in self.image_terms:
                parts[name].append(self._evaluate(name, states[a:b], images))
            if self.progress is not None:
                self.progress(b, n)
        return {name: _concat(name, chunks) for name, chunks in parts.items()}

    def _outputs(self, states: np.ndarray) -> tuple[np.ndarray, dict[str, dict[str, Any]]]:
        """Render (if needed) and score every given state: ``([N, K], {name: evaluate output})``.

        With ``overlap`` (and at least :data:`MIN_OVERLAP` states) the light terms are submitted
        to the worker threads first and collected after the model terms."""
        background = self.overlap and len(states) >= MIN_OVERLAP
        light = {name: self._pool.submit(self._timed_evaluate, name, states, None)
                 for name in self.light_terms} if background else {}
        outs = self._image_outputs(states) if self.needs_images else {}
        for name in self.model_terms:
            if name not in outs:
                outs[name] = self._evaluate(name, states, None)
        for name in self.light_terms:
            outs[name] = self._collect(name, light[name]) if name in light else self._evaluate(name, states, None)
        cols = [np.asarray(outs[name]["reward"], dtype=np.float64).reshape(len(states)) for name in self.names]
        return (np.stack(cols, axis=-1) if cols else np.zeros((len(states), 0))), {n: outs[n] for n in self.names}

    def score(self, states: np.ndarray) -> np.ndarray:
        """Unweighted term values of every given state, no dedupe, no cache: ``[N, K]``."""
        return self._outputs(np.asarray(states, dtype=np.float64))[0]

    def parts(self, states: np.ndarray) -> np.ndarray:
        """Unweighted term values ``[N, K]``, each distinct state scored once (and, with ``cache``,
        never again in this episode)."""
        states = np.asarray(states, dtype=np.float64)
        self.n_evaluations += len(states)
        first, inverse, keys = unique_states(self.core, states)
        values = np.empty((len(first), len(self.names)))
        todo = np.arange(len(first))
        if self.cache_enabled and len(first):
            raw = np.ascontiguousarray(keys[first]).tobytes()  # one copy, then a bytes slice per key
            width = len(raw) // len(first)
            uniq_keys = [raw[i:i + width] for i in range(0, len(raw), width)]
            found = [self.cache.get(k) for k in uniq_keys]
            hit = np.array([v is not None for v in found], dtype=bool)
            if hit.any():
                values[hit] = np.stack([v for v in found if v is not None])
            todo = np.flatnonzero(~hit)
        if len(todo):
            values[todo] = self.score(states[first[todo]])
            self.n_unique += len(todo)
            if self.cache_enabled:  # rows of a fresh copy, inserted in key order as before
                new = [uniq_keys[u] for u in todo]
                self.cache.update(zip(new, values[todo]))
                self._order.extend(new)
        return values[inverse]

    def total(self, states: np.ndarray, t: int) -> np.ndarray:
        """(2.29) of ``states [N, D]`` with the weights of env step ``t``: ``[N]``."""
        return weighted_sum(self.parts(states), self.weights_at(t))

    def evaluate(self, states: np.ndarray, t: int) -> dict[str, Any]:
        """Every state scored (no cache), with what the record needs: ``{"total": [N], "parts":
        {name: [N]}, "weights": {name: float}, "diagnostics": {key: [N]}}``; the diagnostics are
        those of every term's ``diagnostics(out)``, in term order (two terms may not share a key)."""
        states = np.asarray(states, dtype=np.float64)
        values, outs = self._outputs(states)
        weights = self.weights_at(t)
        diagnostics: dict[str, Any] = {}
        for name in self.names:
            term = self.terms[name]
            if not hasattr(term, "diagnostics"):
                continue
            for key, value in term.diagnostics(outs[name]).items():
                check(key not in diagnostics, f"reward: terms report the diagnostic {key!r} twice", FlatplayError)
                diagnostics[key] = value
        return {"total": weighted_sum(values, weights),
                "parts": {name: values[:, k] for k, name in enumerate(self.names)},
                "weights": {name: float(weights[k]) for k, name in enumerate(self.names)},
                "diagnostics": diagnostics}

    # the cache as arrays, for the resume files ------------------------------------------------------
    def cache_arrays(self, start: int = 0) -> dict[str, np.ndarray]:
        """The cache entries from the ``start``-th on, in insertion order (dicts keep it), so that a
        run directory can persist only what each step added."""
        if len(self._order) != len(self.cache):  # the dict was changed from outside: its own order
            self._order = list(self.cache)
        keys = self._order[start:]
        if not keys:
            return {"cache_keys": np.zeros(0, dtype="S1"), "cache_values": np.zeros((0, len(self.names)))}
        return {"cache_keys": np.array(keys, dtype=f"S{max(len(k) for k in keys)}"),
                "cache_values": np.stack([self.cache[k] for k in keys])}

    def close(self) -> None:
        """Stop the worker threads (they also end with the process)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
            self.overlap = self.render_ahead = False

    def load_cache(self, keys: np.ndarray, values: np.ndarray) -> None:
        """Restore cache entries saved by :meth:`cache_arrays`."""
        width = len(self.core.key(np.zeros((1, self.core.state_dim)))[0].tobytes())
        # numpy "S" strings drop trailing NUL bytes; pad back to the key width
        self.cache = {bytes(k).ljust(width, b"\0"): np.asarray(v, dtype=np.float64) for k, v in zip(keys, values)}
        self._order = list(self.cache)


def _on_accelerator(term: Any) -> bool:
    """Whether ``term``'s scorer runs on something other than a CPU (its ``device``: a
    ``torch.device`` or a string such as ``"cuda:1"``); False when it says nothing."""
    device = getattr(getattr(term, "scorer", None), "device", None)
    if device is None:
        return False
    kind = getattr(device, "type", None) or str(device).split(":")[0]
    return kind != "cpu"


def _concat(name: str, chunks: list[dict[str, Any]]) -> dict[str, Any]:
    """One ``evaluate`` output from the outputs of consecutive chunks (arrays along axis 0, lists
    joined)."""
    out: dict[str, Any] = {}
    for key in chunks[0]:
        values = [c[key] for c in chunks]
        if all(isinstance(v, np.ndarray) and v.ndim >= 1 for v in values):
            out[key] = np.concatenate(values)
        elif all(isinstance(v, list) for v in values):
            out[key] = [x for v in values for x in v]
        else:
            raise FlatplayError(f"reward: term {name!r} returned {key!r} that is not one value per state, so its "
                                "images cannot be scored in chunks; pass overlap=False to TotalReward")
    return out
