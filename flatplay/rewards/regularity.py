"""The regularity reward RaIR (Sancaktar et al. 2023; thesis (2.25)-(2.28), (C.1), Table C.2).

A state is factorised into entities ``x_1 .. x_n`` (ShapeGridWorld: object cells; Tangram: piece
vertices or pivots), the relations between them are discretised, and the reward is the negative
entropy of the multiset of discretised relations: many repeated relations = a regular arrangement.

Relations (2.28):
  * ``bidirectional=False``: ``|x_i - x_j|`` per axis over the pairs ``i < j`` (n(n-1)/2 relations);
  * ``bidirectional=True``: the signed ``x_i - x_j`` over all ordered pairs ``i != j`` (n(n-1)).

Discretisation (C.1): ``granularity * floor(D * precision / granularity)``. (C.1) as printed omits
``precision`` in the non-bidirectional branch; we apply it in both branches (Table C.2 uses precision
28 for Tangram's unit canvas, which only makes sense if it scales the relations). Since equal bins
are equal bin indices, the multiset is counted on ``floor(D * precision / granularity)``. Before the
floor 1e-9 is added, so that grid-aligned float coordinates (e.g. 3/28 * 28 = 2.9999999999999996)
land in the bin they mean.

Counting is collision-free and vectorised over all batch dimensions: bin-index vectors are mapped
one-to-one to int64 scalars by a mixed radix over the observed range of each axis (not a fixed base,
so large or negative values cannot collide), sorted per batch element, and runs of equal keys are
counted; where the ranges would not fit in 62 bits the rows are sorted lexicographically instead.

Local regularity (the thesis's future work): with a ``radius`` only pairs whose Euclidean distance is
``< radius`` (in entity coordinates, before discretisation) are counted. The normalised form still
divides by the log of the number of *all* relations so that values are comparable across states;
note that a state with no close pairs has entropy 0 (maximal regularity), so a local term is meant to
be combined with a global one.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from flatplay.errors import ConfigError, check

_TOLERANCE = 1e-9  # added before the floor of (C.1); see the module docstring


def relations(entities: np.ndarray, bidirectional: bool = False) -> np.ndarray:
    """Pairwise relations ``D [..., m, d]`` of ``entities [..., n, d]`` (2.28): absolute per axis
    over the pairs ``i < j``, or signed over ``i != j`` when ``bidirectional``."""
    x = np.asarray(entities, dtype=np.float64)
    n = x.shape[-2]
    if bidirectional:
        i, j = np.nonzero(~np.eye(n, dtype=bool))
    else:
        i, j = np.triu_indices(n, k=1)
    d = np.take(x, i, axis=-2) - np.take(x, j, axis=-2)  # (np.take: several times faster than x[..., i, :])
    return d if bidirectional else np.abs(d)


def discretize(d: np.ndarray, precision: float = 1, granularity: float = 1) -> np.ndarray:
    """Bin indices ``floor(D * precision / granularity)`` of (C.1) (float64, exact integers).

    The bin of a relation is ``granularity * index``; two relations share a bin exactly when their
    indices are equal, so the index is what is counted.
    """
    _check_resolution(precision, granularity)
    v = np.asarray(d, dtype=np.float64) * (precision / granularity)
    return np.floor(v + _TOLERANCE) + 0.0  # + 0.0 turns -0.0 into 0.0


def multiset_entropy(keys: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Entropy (natural log) of the multiset of rows of ``keys [..., m, d]`` per batch element (2.27).

    ``mask [..., m]`` (optional) selects the rows that count. Returns ``(H [...], count [...])``,
    ``count`` being the number of rows counted; ``H = 0`` where nothing is counted.

    Counting is exact. Integer-valued rows (bin indices) whose value ranges fit are mapped one-to-one
    to int64 scalars by a mixed radix over the *observed* range of every column and sorted per batch
    element; any other rows are sorted lexicographically together with their batch index.
    """
    keys = np.asarray(keys, dtype=np.float64)
    batch_shape, (m, d) = keys.shape[:-2], keys.shape[-2:]
    b = int(np.prod(batch_shape, dtype=np.int64))
    rows = keys.reshape(b, m, d)
    keep = None if mask is None else np.broadcast_to(np.asarray(mask, dtype=bool), batch_shape + (m,)).reshape(b, m)
    total = np.full(b, float(m)) if keep is None else keep.sum(axis=1).astype(np.float64)
    if b * m == 0:
        return np.zeros(batch_shape), total.reshape(batch_shape)
    scalar = _exact_scalar_keys(rows)
    if scalar is not None:
        run_owner, runs = _runs_of_scalars(scalar, keep)
    else:
        run_owner, runs = _runs_of_rows(rows, keep)
    p = runs / total[run_owner]  # (2.27): multiplicity / number of relations
    h = -np.bincount(run_owner, weights=p * np.log(p), minlength=b) + 0.0
    return h.reshape(batch_shape), total.reshape(batch_shape)


def _exact_scalar_keys(rows: np.ndarray) -> np.ndarray | None:
    """``rows [b, m, d]`` -> one-to-one int64 keys ``[b, m]`` (>= 0), or None where impossible
    (non-integer values, or value ranges whose product does not fit in 62 bits)."""
    if not (np.all(np.abs(rows) <= 2.0**52)):
        return None
    ints = rows.astype(np.int64)
    if not np.array_equal(ints, rows):
        return None
    cols = ints.reshape(-1, ints.shape[-1])  # per column: far faster than a reduction over axes (0, 1)
    lo = np.array([cols[:, k].min() for k in range(cols.shape[1])])
    hi = np.array([cols[:, k].max() for k in range(cols.shape[1])])
    spans = [int(h) - int(l) + 1 for l, h in zip(lo, hi)]
    if int(np.prod([float(s) for s in spans])) >= 2**62:
        return None
    key = ints[..., 0] - lo[0]
    for k in range(1, rows.shape[-1]):
        key = key * spans[k] + (ints[..., k] - lo[k])
    return key


def _runs_of_scalars(key: np.ndarray, keep: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Sort each batch row of ``key [b, m]`` and return (owner, length) of every run of equal keys;
    entries outside ``keep`` get the key -1 and their runs are dropped."""
    b, m = key.shape
    if keep is not None:
        key = np.where(keep, key, -1)
    s = np.sort(key, axis=1)
    new_run = np.ones((b, m), dtype=bool)
    new_run[:, 1:] = s[:, 1:] != s[:, :-1]
    starts = np.flatnonzero(new_run)
    runs = np.diff(np.append(starts, b * m)).astype(np.float64)
    owner = starts // m
    if keep is not None:
        counted = s.reshape(-1)[starts] >= 0
        owner, runs = owner[counted], runs[counted]
    return owner, runs


def _runs_of_rows(rows: np.ndarray, keep: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`_runs_of_scalars` for arbitrary float rows ``[b, m, d]`` (lexicographic sort)."""
    b, m, d = rows.shape
    flat = rows.reshape(b * m, d)
    owner = np.repeat(np.arange(b), m)
    if keep is not None:
        flat, owner = flat[keep.reshape(-1)], owner[keep.reshape(-1)]
    if flat.shape[0] == 0:
        return owner, np.zeros(0)
    # lexsort: the last key is the primary one -> (batch, column 0, column 1, ...)
    order = np.lexsort(tuple(flat[:, k] for k in range(d - 1, -1, -1)) + (owner,))
    flat, owner = flat[order], owner[order]
    new_run = np.ones(flat.shape[0], dtype=bool)
    new_run[1:] = (owner[1:] != owner[:-1]) | np.any(flat[1:] != flat[:-1], axis=1)
    starts = np.flatnonzero(new_run)
    return owner[starts], np.diff(np.append(starts, flat.shape[0])).astype(np.float64)


def rair(
    entities: np.ndarray,
    precision: float = 1,
    granularity: float = 1,
    bidirectional: bool = False,
    normalize: bool = False,
    radius: float | None = None,
) -> np.ndarray:
    """RaIR ``R = -H(Omega(s))`` (2.25)-(2.28) with the resolution of (C.1), for ``entities [..., n, d]``.

    Returns float64 ``[...]``. ``normalize`` divides ``H`` by ``log`` of the number of relations
    (``log C(n, 2)`` for the default, Section 2.3.4), giving a reward in ``[-1, 0]``. ``radius``
    (optional) counts only pairs closer than it (local regularity; see the module docstring).
    Example: four collinear points at 0, 1, 2, 3 have relations {1, 2, 3, 1, 2, 1}, so
    ``H = -(1/2 log 1/2 + 1/3 log 1/3 + 1/6 log 1/6) = 1.011`` and ``rair = -1.011``.
    """
    x = np.asarray(entities, dtype=np.float64)
    check(x.ndim >= 2, f"rair: entities must have shape [..., n, d], got shape {x.shape}")
    check(bool(np.all(np.isfinite(x))), "rair: entities must be finite numbers")
    check(radius is None or radius > 0, f"rair: radius must be positive or None, got {radius!r}")
    _check_resolution(precision, granularity)
    fast = _integer_entropy(x, precision, granularity, bidirectional) if radius is None else None
    if fast is not None:
        h, m = fast
    else:
        d = relations(x, bidirectional)
        mask = None if radius is None else np.sum(d * d, axis=-1) < radius * radius
        h, _ = multiset_entropy(discretize(d, precision, granularity), mask)
        m = d.shape[-2]
    if normalize:
        h = h / np.log(m) if m > 1 else np.zeros_like(h)
    return 0.0 - h  # (no -0.0 in logs)


def _integer_entropy(x: np.ndarray, precision: float, granularity: float,
                     bidirectional: bool) -> tuple[np.ndarray, int] | None:
    """``(H [...], m)`` of (2.27) for integer entities at unit resolution (``precision ==
    granularity``, e.g. ShapeGridWorld cells), else None. The bins are then the integer relations
    themselves (``floor(d + 1e-9) == d``), so they are computed in int32 and keyed with the same
    mixed radix over the observed ranges as :func:`_exact_scalar_keys`: the same runs in the same
    order, hence the same entropies bit for bit, in about half the time of the float path."""
    if precision / granularity != 1.0 or x.shape[-2] < 2 or x.size == 0:
        return None
    if not (float(x.max()) - float(x.min()) < 2.0**14 and abs(float(x.max())) < 2.0**30
            and abs(float(x.min())) < 2.0**30):
        return None
    xi = x.astype(np.int32)
    if not np.array_equal(xi, x):
        return None
    batch, (n, dim) = x.shape[:-2], x.shape[-2:]
    b = int(np.prod(batch, dtype=np.int64))
    i, j = np.nonzero(~np.eye(n, dtype=bool)) if bidirectional else np.triu_indices(n, k=1)
    xi = xi.reshape(b, n, dim)
    d = np.take(xi, i, axis=1) - np.take(xi, j, axis=1)  # int32 [b, m, dim]
    if not bidirectional:
        np.abs(d, out=d)
    cols = d.reshape(-1, dim)
    lo = [int(cols[:, k].min()) for k in range(dim)]
    spans = [int(cols[:, k].max()) - lo[k] + 1 for k in range(dim)]
    key = (d[..., 0] - lo[0]).astype(np.int64 if np.prod([float(v) for v in spans]) >= 2**31 else np.int32)
    for k in range(1, dim):
        key = key * spans[k] + (d[..., k] - lo[k])
    m = d.shape[1]
    run_owner, runs = _runs_of_scalars(key, None)
    p = runs / np.full(b, float(m))[run_owner]  # exactly multiset_entropy's (2.27)
    h = -np.bincount(run_owner, weights=p * np.log(p), minlength=b) + 0.0
    return h.reshape(batch), m


def _check_resolution(precision: Any, granularity: Any) -> None:
    for name, value in (("precision", precision), ("granularity", granularity)):
        ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
        check(ok and np.isfinite(value) and value > 0,
              f"rair: {name} must be a positive number, got {value!r}")


_TERM_KEYS = {"precision", "granularity", "radius", "weight", "bidirectional"}


class Regularity:
    """RaIR as a reward term (Table C.2): ``__call__(states, images=None) -> float64 [N]``.

    ``core.entities(states, kind=entities)`` gives the entities (``entities=None``: the core's
    default, e.g. grid cells in ShapeGridWorld; Tangram: ``"vertices"`` or ``"pivots"``). Defaults are
    those of Table C.2 except ``precision``, which must suit the coordinates (1 for ShapeGridWorld
    cells, 28 for Tangram's unit canvas).

    ``terms`` combines several RaIR terms, each a mapping with optional ``precision``,
    ``granularity``, ``radius`` (local regularity), ``bidirectional`` (default: the constructor's
    values) and ``weight`` (default 1); the reward is ``sum_k weight_k * RaIR_k``.
    """

    name = "regularity"
    needs_images = False

    def __init__(
        self,
        core: Any,
        precision: float = 1,
        granularity: float = 1,
        bidirectional: bool = False,
        normalize: bool = True,
        entities: str | None = None,
        terms: Sequence[Mapping[str, Any]] | None = None,
    ):
        self.core = core
        self.entities = entities
        self.normalize = bool(normalize)
        if terms is None:
            terms = [{}]
        check(len(terms) > 0, "regularity: terms must be a non-empty list or None")
        self.terms: list[dict[str, Any]] = []
        for k, term in enumerate(terms):
            if not isinstance(term, Mapping):
                raise ConfigError(f"regularity: terms[{k}] must be a mapping, got {term!r}")
            unknown = set(term) - _TERM_KEYS
            check(not unknown, f"regularity: terms[{k}] has unknown keys {sorted(unknown)}; "
                               f"allowed: {sorted(_TERM_KEYS)}")
            spec = {"precision": precision, "granularity": granularity, "radius": None,
                    "bidirectional": bool(bidirectional), "weight": 1.0, **term}
            _check_resolution(spec["precision"], spec["granularity"])
            check(spec["radius"] is None or spec["radius"] > 0,
                  f"regularity: terms[{k}].radius must be positive or None, got {spec['radius']!r}")
            check(np.isfinite(float(spec["weight"])),
                  f"regularity: terms[{k}].weight must be a finite number, got {spec['weight']!r}")
            self.terms.append(spec)

    def reset(self, initial_state: np.ndarray | None = None, initial_image: np.ndarray | None = None) -> None:
        """RaIR has no episode baseline; present for the reward-term protocol."""

    def entities_of(self, states: np.ndarray) -> np.ndarray:
        """Entity coordinates ``[..., n, d]`` of ``states [..., D]``."""
        if self.entities is None:
            return self.core.entities(states)
        return self.core.entities(states, kind=self.entities)

    def evaluate(self, states: np.ndarray, images: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """``reward [...]`` plus ``rair [K, ...]``, the unweighted value of every term."""
        x = self.entities_of(states)
        values = np.stack([
            rair(x, t["precision"], t["granularity"], t["bidirectional"], self.normalize, t["radius"])
            for t in self.terms
        ])
        weights = np.array([float(t["weight"]) for t in self.terms]).reshape((-1,) + (1,) * (values.ndim - 1))
        return {"reward": np.sum(weights * values, axis=0), "rair": values}

    def __call__(self, states: np.ndarray, images: np.ndarray | None = None) -> np.ndarray:
        return self.evaluate(states, images)["reward"]

    def diagnostics(self, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """What a per-step record keeps of :meth:`evaluate`'s output: ``rair``, the term's reward."""
        return {"rair": out["reward"]}
