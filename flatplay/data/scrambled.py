"""Scrambled digits: a curriculum of negatives between random arrangements and real digits.

A registered training digit with a fraction ``f`` of its lit cells moved to random free cells of
the grid (cells the digit does not occupy), labelled with the soft target
``w * onehot + (1 - w) * uniform``, ``w = (1 - f) ** power``. ``f = 0`` is the digit itself
(one-hot), ``f = 1`` a random arrangement of the digit's pixels (uniform). Trained with the same
cross-entropy-to-target term as the random arrangements (Appendix E), these give the reward a slope
from random towards real digits (the false-positive / noise trade-off of Section 3.2): the more of
a digit's strokes are in place, the more confident the model may be.

Graded by distance (``ramp``, :func:`graded_fractions`): a moved cell counts towards ``f`` by how far
it lands from the cells that stayed, ``min(1, (d - 1) / ramp)`` for Euclidean distance ``d`` in
cells, instead of fully wherever it lands. A dot put back beside the strokes then costs nothing and
one parked in a far corner the most, so the target rises all the way as a stray dot comes home:
the slope a planner that moves one dot at a time can climb (free play's stray dots sit at their
random start, where every move of up to 7 cells looked no better to the ungraded model). Measured
in free play, it did not help (docs/recognizability.md, "Where the stray dots come from").
"""

from __future__ import annotations

import numpy as np


def _move_cells(cells: np.ndarray, counts, width: int, height: int, rng: np.random.Generator,
                min_dist: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Move ``counts(m_i)`` of row ``i``'s ``m_i`` present cells to distinct random free cells (with
    ``min_dist``: free cells at least that far (Euclidean, in cells) from every cell of the row,
    or any free cell where too few are). Returns ``(cells [N, n, 2], moved bool [N, n])``."""
    cells = np.asarray(cells, dtype=np.int64)
    out = cells.copy()
    moved = np.zeros(cells.shape[:2], dtype=bool)
    grid = None if min_dist is None else np.stack(np.meshgrid(np.arange(width), np.arange(height)), -1).reshape(-1, 2)
    for i in range(len(cells)):
        present = np.flatnonzero((cells[i] >= 0).all(-1))
        k = counts(i, len(present))
        if k == 0:
            continue
        occupied = np.zeros(width * height, dtype=bool)
        occupied[cells[i, present, 1] * width + cells[i, present, 0]] = True
        pool = np.flatnonzero(~occupied)
        if grid is not None:  # cell id y * width + x, as ``occupied``
            d2 = ((grid[pool][:, None, :] - cells[i, present][None]) ** 2).sum(-1).min(1)
            far = pool[d2 >= min_dist ** 2]
            pool = far if len(far) >= k else pool
        which = rng.choice(present, size=k, replace=False)
        ids = rng.choice(pool, size=k, replace=False)
        out[i, which] = np.stack([ids % width, ids // width], axis=-1)
        moved[i, which] = True
    return out, moved


def scramble_cells(cells: np.ndarray, fractions: np.ndarray, width: int, height: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Move ``round(f * m)`` of each row's ``m`` present cells to distinct random free cells.

    ``cells int [N, n, 2]`` ((x, y), -1 = absent), ``fractions [N]`` in [0, 1]. Returns
    ``(scrambled cells [N, n, 2], moved bool [N, n])``; the realised fraction is
    ``moved.sum(1) / m`` (use it for the target). Absent slots stay absent.
    """
    return _move_cells(cells, lambda i, m: int(round(float(fractions[i]) * m)), width, height, rng)


def scrambled_targets(labels: np.ndarray, fractions: np.ndarray, num_classes: int,
                      power: float = 1.0) -> np.ndarray:
    """``float32 [N, C]``: ``w * onehot(label) + (1 - w) / C``, ``w = (1 - f) ** power``; rows sum to 1."""
    w = np.clip(1.0 - np.asarray(fractions, dtype=np.float64), 0.0, 1.0) ** float(power)
    onehot = np.eye(num_classes)[np.asarray(labels, dtype=np.int64)]
    return (w[:, None] * onehot + (1.0 - w[:, None]) / num_classes).astype(np.float32)


def scrambled_digits(cells: np.ndarray, labels: np.ndarray, n: int, num_classes: int, width: int,
                     height: int, seed: int = 0, power: float = 1.0, values: np.ndarray | None = None,
                     ramp: float | None = None):
    """``n`` scrambled copies of randomly chosen rows: ``(cells, values or None, targets, fractions)``.

    ``f ~ U(0, 1)`` per copy; ``fractions`` are the realised ones (moved / present, or with ``ramp``
    the distance-graded ones of :func:`graded_fractions`).
    """
    rng = np.random.default_rng(seed)
    pick = rng.integers(len(cells), size=n)
    f = rng.uniform(0.0, 1.0, size=n)
    out, moved = scramble_cells(cells[pick], f, width, height, rng)
    return _soft_copies(cells, labels, values, pick, out, moved, num_classes, power, ramp)


def graded_fractions(cells: np.ndarray, moved: np.ndarray, ramp: float) -> np.ndarray:
    """``[N]``: each row's moved cells weighed by how far they landed, over its present cells.

    A moved cell at Euclidean distance ``d`` (in cells) from the nearest cell that did not move
    counts ``min(1, (d - 1) / ramp)``: 0 right beside the strokes (``d = 1``), 1 at ``ramp + 1``
    cells or more, or when every cell moved (no stroke is left to be near). Ungraded, each counts 1.
    """
    cells = np.asarray(cells, dtype=np.float64)
    present = (cells >= 0).all(-1)
    out = np.zeros(len(cells))
    for i in range(len(cells)):
        here, stay = moved[i] & present[i], ~moved[i] & present[i]
        if not here.any():
            continue
        if not stay.any():
            out[i] = here.sum()
        else:
            d = np.sqrt(((cells[i, here][:, None] - cells[i, stay][None]) ** 2).sum(-1)).min(1)
            out[i] = np.clip((d - 1.0) / ramp, 0.0, 1.0).sum()
    return out / np.maximum(present.sum(1), 1)


def _soft_copies(cells, labels, values, pick, out, moved, num_classes: int, power: float,
                 ramp: float | None = None):
    """``(cells, values or None, targets, fractions)`` of the copies ``pick`` after their cells were
    moved (``out``, ``moved``): the realised fraction moved / present (with ``ramp``, graded by
    distance: :func:`graded_fractions`), targets by it and ``power``."""
    present = np.maximum((cells[pick] >= 0).all(-1).sum(1), 1)
    realised = moved.sum(1) / present if ramp is None else graded_fractions(out, moved, ramp)
    vals = None if values is None else np.asarray(values)[pick]
    return out, vals, scrambled_targets(labels[pick], realised, num_classes, power), realised


def stray_cells(cells: np.ndarray, counts: np.ndarray, width: int, height: int, min_dist: float,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Move ``counts[i]`` of row ``i``'s present cells to free cells at least ``min_dist`` cells
    (Euclidean) from every cell of the digit: stray dots away from the strokes. Where no such cell
    is free, any free cell. Returns ``(cells [N, n, 2], moved bool [N, n])`` like
    :func:`scramble_cells`."""
    return _move_cells(cells, lambda i, m: min(int(counts[i]), m), width, height, rng, min_dist)


def stray_digits(cells: np.ndarray, labels: np.ndarray, n: int, num_classes: int, width: int, height: int,
                 seed: int = 0, power: float = 12.0, max_strays: int = 3, min_dist: float = 4.0,
                 values: np.ndarray | None = None, ramp: float | None = None):
    """``n`` copies of randomly chosen rows with ``k ~ U{1..max_strays}`` cells moved far from the
    digit (:func:`stray_cells`), soft targets as :func:`scrambled_targets` with the moved fraction and
    ``power`` (12: one stray of 20 cells keeps weight 0.54, two 0.28, three 0.14); with ``ramp`` the
    fraction is graded by how far each stray landed (:func:`graded_fractions`; ``min_dist=1`` then
    lets strays land anywhere). Returns ``(cells, values or None, targets, fractions)``."""
    rng = np.random.default_rng(seed)
    pick = rng.integers(len(cells), size=n)
    counts = rng.integers(1, max_strays + 1, size=n)
    out, moved = stray_cells(cells[pick], counts, width, height, min_dist, rng)
    return _soft_copies(cells, labels, values, pick, out, moved, num_classes, power, ramp)
