"""Closeness reward (Section 3.3, eq. (3.1), Table C.3): how near a state is to a target creation.

The reward is the negative of a distance between the current creation ``i`` and the target ``t``:

- ``kind="dense"``: the L2 distance ``||i - t||_2``;
- ``kind="sparse"`` (sparse incremental, the thesis default): ``Delta(i, t) = sum_k 1_eps(i_k - t_k)``
  (3.1), the number of compared dimensions that differ by more than ``epsilon`` (default 0.051).

Both are multiplied by ``scale`` (Table C.3 ``reward_scale``).

Which dimensions are compared is the env core's knowledge: the coordinates of its closeness points
(``core.closeness_points``). In Tangram they are the 23 true corners of the pieces (46 values, canvas
units), not the poses: the thesis's Tangram state *is* these vertex coordinates, so (3.1) and its
epsilon = 0.051 were tuned on them, and corners put x, y and rotation on one scale (an angle error
shows as corner displacement proportional to the piece's size). An env without closeness points
(ShapeGridWorld) refuses the term with a ConfigError.

One refinement keeps the reward a function of the image: the core may group its points into rigid
polygons (``core.closeness_groups``, Tangram: the corners of each piece), and a group is matched to
its target with the relabelling of its corners of least L2 distance among the polygon's
*symmetries*, so a square turned by 90 degrees or a parallelogram turned by 180 degrees, which look
the same, count as reached. Only relabellings that map the target polygon onto itself are allowed,
and only those the state's polygon can reach: rotations (cyclic shifts keeping every corner
distance) when it has the target's orientation, reflections when it is mirrored (its corners run
the other way round, a flipped Tangram piece). An arbitrary cyclic shift of a triangle's corners
would match it to a triangle turned by about 120 degrees, a false local minimum of the dense
distance in which pieces settled turned the wrong way and jammed the figure. Points in no group are
compared as labelled.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from flatplay.errors import check

KINDS = ("sparse", "dense")


def _dihedral(k: int) -> np.ndarray:
    """All ``2k`` relabellings ``[2k, k]`` of a k-gon's corners that keep it the same polygon."""
    i = np.arange(k)
    return np.array([(i + r) % k for r in range(k)] + [(r - i) % k for r in range(k)])


def _symmetries(corners: np.ndarray, labels: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``[2, 2k]`` masks of the relabellings ``labels`` under which the polygon ``corners [k, 2]``
    maps onto itself: row 0 the proper ones (rotations: cyclic shifts that keep every corner
    distance), row 1 the improper ones (reflections: reversals that keep them). A row with none
    (a parallelogram has no mirror symmetry) falls back to row 0, so a distance is always defined."""
    dist = np.linalg.norm(corners[:, None] - corners[None], axis=-1)
    k = len(corners)
    keeps = np.array([np.abs(dist[np.ix_(lab, lab)] - dist).max() < tol for lab in labels])
    proper = keeps & (np.arange(2 * k) < k)
    improper = keeps & (np.arange(2 * k) >= k)
    return np.stack([proper, improper if improper.any() else proper])


def _orientation(points: np.ndarray) -> np.ndarray:
    """Signs ``[...]`` of the shoelace areas of polygons ``points [..., k, 2]``: +1 when the corners
    run counter-clockwise, -1 clockwise (a mirrored polygon has the other sign)."""
    x, y = points[..., 0], points[..., 1]
    return np.sign((x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y).sum(-1))


@dataclasses.dataclass(frozen=True)
class _Group:
    """Closeness points matched together: ``index [k]`` into the core's points, ``targets [L, k, d]``
    the target's points under each relabelling, ``allowed [2, L]`` which relabellings count for a
    state polygon with the target's orientation (row 0) or the mirrored one (row 1), and whether the
    orientation is defined (a polygon of at least three corners in the plane)."""

    index: np.ndarray
    targets: np.ndarray
    allowed: np.ndarray
    oriented: bool
    orientation: float


def _group(target_points: np.ndarray, index: np.ndarray, polygon: bool) -> _Group:
    corners = target_points[index]  # [k, d]
    if not polygon:
        return _Group(index, corners[None], np.ones((2, 1), dtype=bool), False, 0.0)
    labels = _dihedral(len(corners))
    oriented = corners.shape[-1] == 2 and len(corners) >= 3
    return _Group(index, corners[labels], _symmetries(corners, labels), oriented,
                  float(_orientation(corners)) if oriented else 0.0)


class Closeness:
    """Reward term ``-scale * distance(state, target)`` (3.1), batched over leading dimensions.

    ``target`` is a state of ``core`` (whatever ``core.as_state`` accepts; Tangram also takes the 28
    poses alone) or the name of one of its creations (``core.creation_state``: a Tangram figure of
    :mod:`flatplay.figures`).
    """

    needs_images = False

    def __init__(self, core, target, kind: str = "sparse", epsilon: float = 0.051, scale: float = 1.0,
                 name: str = "closeness"):
        check(kind in KINDS, f"closeness: kind must be one of {list(KINDS)}, got {kind!r}")
        check(isinstance(epsilon, (int, float)) and epsilon >= 0,
              f"closeness: epsilon must be a number >= 0, got {epsilon!r}")
        self.core, self.kind, self.epsilon, self.scale, self.name = core, kind, float(epsilon), float(scale), name
        # the points of no state: raises the env's ConfigError when it has no closeness points
        core.closeness_points(np.zeros((0, core.state_dim)))
        if isinstance(target, str):
            target = core.creation_state(target)
        self.target = core.as_state(target, "closeness: target")
        points = np.asarray(core.closeness_points(self.target), dtype=np.float64)  # [K, d]
        groups = [np.asarray(g, dtype=np.int64) for g in core.closeness_groups()]
        loose = np.setdiff1d(np.arange(len(points)), np.concatenate(groups) if groups else [])
        self._groups = [_group(points, g, True) for g in groups]
        if len(loose):
            self._groups.append(_group(points, loose, False))
        self._n_dims = int(points.size)

    @property
    def n_dims(self) -> int:
        """How many dimensions (3.1) sums over (46 for all seven Tangram pieces)."""
        return self._n_dims

    def reset(self, initial_state: Any = None, initial_image: Any = None) -> None:
        """No episode baseline: the target is fixed."""

    def distances(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(l2 [...], count [...])``: the dense distance and the number of dimensions off by more
        than epsilon (3.1), both with the relabelling of least L2 distance per group."""
        states = np.asarray(states, dtype=np.float64)
        points = self.core.closeness_points(states)  # [..., K, d]
        sq = np.zeros(states.shape[:-1])
        count = np.zeros(states.shape[:-1], dtype=np.int64)
        for g in self._groups:
            corners = points[..., g.index, :]  # [..., k, d]
            diff = corners[..., None, :, :] - g.targets  # [..., L, k, d]
            per_label = (diff ** 2).sum((-1, -2))  # [..., L]
            # only the symmetries the state's polygon can take: rotations with the target's
            # orientation, reflections when it is mirrored
            if g.oriented:
                mirrored = _orientation(corners) != g.orientation
                allowed = g.allowed[mirrored.astype(np.int64)]  # [..., L]
            else:
                allowed = g.allowed[0]
            best = np.where(allowed, per_label, np.inf).argmin(-1)[..., None]  # least L2
            sq += np.take_along_axis(per_label, best, -1)[..., 0]
            far = (np.abs(diff) > self.epsilon).sum((-1, -2))
            count += np.take_along_axis(far, best, -1)[..., 0]
        return np.sqrt(sq), count

    def __call__(self, states: np.ndarray, images: np.ndarray | None = None) -> np.ndarray:
        """Rewards ``[...]``: ``-scale * ||i - t||`` (dense) or ``-scale * Delta(i, t)`` (3.1)."""
        l2, count = self.distances(states)
        return -self.scale * (l2 if self.kind == "dense" else count.astype(np.float64))

    def reached(self, states: np.ndarray) -> np.ndarray:
        """True where every compared dimension is within epsilon of the target (Delta = 0)."""
        return self.distances(states)[1] == 0

    def evaluate(self, states: np.ndarray, images: np.ndarray | None = None) -> dict[str, np.ndarray]:
        l2, count = self.distances(states)
        reward = -self.scale * (l2 if self.kind == "dense" else count.astype(np.float64))
        return {"reward": reward, "distance": l2, "n_far": count, "reached": count == 0}

    def diagnostics(self, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """What a per-step record keeps of :meth:`evaluate`'s output: ``closeness_reached``."""
        return {"closeness_reached": out["reached"]}
