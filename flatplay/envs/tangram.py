"""The Tangram environment (Sections 2.6.2, A.2; Table A.4): a batched pure core and its wrapper.

State ``[..., 30]``: for each of the seven pieces ``(x, y, angle, flipped)`` (pivot in the unit
canvas, y up; angle in units of pi in [0, 2); flipped 0/1), then ``(current, t)``: the piece the next
action moves and how many steps it has been moved (round robin), or the piece last chosen by the
agent (``selection="agent"``, t = 0), or (first movable piece, 0) when all pieces move at once.
Vertices are derived (:mod:`flatplay.envs.geometry`); the thesis's own state listed the 46 vertex
coordinates instead.

Action per moved piece: ``(x, y[, rotation][, flip])`` in [-1, 1] (Section A.2). A discrete
dimension (``x_size > 1``) maps uniformly to integers in ``[-x_step, x_step]`` grid steps of
``1 / x_size``; a continuous one (size 1) moves ``a / x_step`` canvas widths. Rotation likewise with
``r_size`` steps per pi and ``r_step``. Flip for a > 0. ``persistency = k >= 1`` moves one piece for k
steps before cycling to the next movable one; ``persistency = 0`` moves all movable pieces at once
(action ``dof * n_movable``); ``selection = "agent"`` adds a last action dimension choosing the piece.

A move is valid only if every vertex of the moved pieces stays in the canvas and no two pieces
overlap (separating-axis test with a small tolerance, so touching is allowed); an invalid move is
rejected whole.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

import cv2
import numpy as np

from flatplay.envs import geometry as geo
from flatplay.envs.actions import to_flip, to_index, to_steps
from flatplay.envs.core import EnvCore
from flatplay.envs.gym import make_env_class
from flatplay.envs.params import Checker
from flatplay.errors import FlatplayError
from flatplay.figures import (FIGURES_FILE, augment_figure, figure_categories, figure_category, figure_names,
                              figure_state, read_library)

POSE_DIM = 4
STATE_DIM = geo.N_PIECES * POSE_DIM + 2
CANVAS = (0.0, 0.0, 1.0, 1.0)
MODES = ("color", "grayscale")
_check = Checker("Tangram")
CONTROLS = ("all", "limited")
SELECTIONS = ("round_robin", "agent")


def _box(value, name: str):
    if value is None:
        return None
    try:
        box = tuple(float(v) for v in np.asarray(value, dtype=np.float64).reshape(-1))
    except (TypeError, ValueError):
        box = ()
    _check.check(len(box) == 4 and box[0] < box[2] and box[1] < box[3],
                 f"{name} must be (x_min, y_min, x_max, y_max) with x_min < x_max and y_min < y_max, got {value!r}")
    return box


@dataclasses.dataclass(frozen=True)
class TangramParams:
    """Every parameter of Table A.4 (defaults: the thesis's best values), plus rendering options.

    Boundaries are boxes ``(x_min, y_min, x_max, y_max)`` in canvas units. ``max_reset_dist`` is a
    distance in canvas units (-1: unconstrained). ``pieces`` selects a subset (indices or names of
    :data:`geometry.PIECE_NAMES`). The initial layout (what resets start from, whose pieces inside
    ``control_boundaries`` are marked) is ``initial_state`` (28 or 30 values), else the figure
    ``initial_figure``, else the assembled square.
    """

    x_size: int = 1
    y_size: int = 1
    x_step: float = 5
    y_step: float = 5
    r_size: int = 1
    r_step: float = 4
    rotate: bool = True
    flip: bool = False
    persistency: int = 1
    control_boundaries: Optional[tuple] = None
    control_criteria: str = "center"
    control: str = "all"
    staging_boundaries: Optional[tuple] = None
    staging_criteria: str = "complete"
    max_reset_dist: float = -1
    pieces: Optional[tuple] = None
    selection: str = "round_robin"
    image_size: int = 224
    mode: str = "color"
    invert: bool = False
    texture: bool = False
    initial_figure: Optional[str] = None
    initial_state: Optional[tuple] = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        for name in ("x_size", "y_size", "r_size", "image_size"):
            set_(name, _check.integer(name, getattr(self, name), 1))
        for name in ("x_step", "y_step", "r_step"):
            v = _check.number(name, getattr(self, name), above=0)
            size = getattr(self, name[0] + "_size")
            _check.check(size == 1 or v.is_integer(),
                         f"{name} must be an integer on a discrete grid ({name[0]}_size={size}), got {v!r}")
            set_(name, int(v) if size > 1 else v)
        p = _check.integer("persistency", self.persistency, 0)  # 0: all pieces at once
        set_("persistency", p)
        for name in ("rotate", "flip", "invert", "texture"):
            set_(name, _check.boolean(name, getattr(self, name)))
        for name, allowed in (("control_criteria", geo.CRITERIA), ("staging_criteria", geo.CRITERIA),
                              ("control", CONTROLS), ("selection", SELECTIONS), ("mode", MODES)):
            _check.choice(name, getattr(self, name), allowed)
        _check.check(not (self.selection == "agent" and p == 0),
                     "selection='agent' needs persistency >= 1 (persistency=0 moves all pieces at once)")
        set_("control_boundaries", _box(self.control_boundaries, "control_boundaries"))
        set_("staging_boundaries", _box(self.staging_boundaries, "staging_boundaries"))
        _check.check(self.control == "all" or self.control_boundaries is not None,
              "control='limited' needs control_boundaries")
        _check.check(isinstance(self.max_reset_dist, (int, float, np.number)) and
              (self.max_reset_dist == -1 or self.max_reset_dist > 0),
              f"max_reset_dist must be -1 (unconstrained) or > 0, got {self.max_reset_dist!r}")
        if self.pieces is not None:
            idx = []
            for piece in (self.pieces if isinstance(self.pieces, (list, tuple)) else [self.pieces]):
                if isinstance(piece, str) and piece in geo.PIECE_NAMES:
                    idx.append(geo.PIECE_NAMES.index(piece))
                elif isinstance(piece, (int, np.integer)) and not isinstance(piece, bool) and 0 <= piece < 7:
                    idx.append(int(piece))
                else:
                    _check.fail(f"pieces must be indices 0-6 or names in {list(geo.PIECE_NAMES)}, got {piece!r}")
            _check.check(len(idx) > 0, "pieces must name at least one piece")
            set_("pieces", tuple(sorted(set(idx))))
        if self.initial_state is not None:
            state = np.asarray(self.initial_state, dtype=np.float64).reshape(-1)
            _check.check(state.size in (STATE_DIM - 2, STATE_DIM) and np.isfinite(state).all(),
                  f"initial_state must have 28 or 30 finite values, got {state.size}")
            set_("initial_state", tuple(state.tolist()))
        _check.check(self.initial_figure is None or isinstance(self.initial_figure, str),
              f"initial_figure must be a figure name, got {self.initial_figure!r}")


class TangramCore(EnvCore):
    """Batched Tangram (Sections 2.6.2, A.2): see the module docstring for state and actions."""

    name = "tangram"
    title = "Tangram"
    render_params = ("image_size", "mode", "invert", "texture", "staging_boundaries", "staging_criteria")
    params_cls = TangramParams

    def __init__(self, params: Any = None, **overrides: Any):
        super().__init__(params, **overrides)
        prm = self.params
        self.active = np.zeros(geo.N_PIECES, dtype=bool)
        self.active[list(prm.pieces) if prm.pieces is not None else slice(None)] = True
        self.initial = self._initial_layout()
        verts = geo.piece_vertices(self.initial[:-2].reshape(7, POSE_DIM))
        # pieces marked initially by the control boundaries (all when there are none)
        self.marked = self.active.copy()
        if prm.control_boundaries is not None:
            self.marked &= geo.satisfies(verts, prm.control_boundaries, prm.control_criteria)
        self.movable = np.flatnonzero(self.marked if prm.control == "limited" else self.active)
        _check.check(len(self.movable) > 0, "no piece can be moved (control='limited' and no piece "
                                     "of the initial layout lies in control_boundaries)")
        self.dof = 2 + int(prm.rotate) + int(prm.flip)
        # next movable piece after each piece index (round robin)
        self._next = np.array([self.movable[(np.searchsorted(self.movable, i, "right")) % len(self.movable)]
                               for i in range(geo.N_PIECES)])
        self.initial[-2:] = (self.movable[0], 0)
        self._colors = [tuple(int(c) for c in col) for col in geo.COLORS]
        self._shade = _shading(prm.image_size) if prm.texture else None

    def _initial_layout(self) -> np.ndarray:
        prm = self.params
        if prm.initial_state is not None:
            state = np.zeros(STATE_DIM)
            state[:len(prm.initial_state)] = prm.initial_state
            self._check_layout(state, "initial_state")
            return state
        if prm.initial_figure is None:  # the assembled square, whichever library is in use
            state = np.zeros(STATE_DIM)
            state[:28] = np.reshape(read_library(FIGURES_FILE)["square"]["poses"], -1)
            return state
        return figure_state(prm.initial_figure).copy()

    def _check_layout(self, state: np.ndarray, name: str) -> None:
        poses = state[:-2].reshape(7, POSE_DIM)
        verts = geo.piece_vertices(poses)[self.active]
        _check.check(bool(geo.inside_box(verts, CANVAS).all()), f"{name} has a piece outside the canvas")
        ov = geo.overlaps(verts[:, None], verts[None])
        np.fill_diagonal(ov, False)
        _check.check(not ov.any(), f"{name} has overlapping pieces")

    # --- sizes -----------------------------------------------------------------------------------
    @property
    def state_dim(self) -> int:
        return STATE_DIM

    @property
    def action_dim(self) -> int:
        if self.params.persistency == 0:
            return self.dof * len(self.movable)
        return self.dof + int(self.params.selection == "agent")

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return (self.params.image_size, self.params.image_size, 3)

    @property
    def n_objects(self) -> int:
        """The number of pieces in play (``pieces``; all seven by default)."""
        return int(self.active.sum())

    def focus(self, states: np.ndarray, i: Any) -> np.ndarray:
        """States with the ``i``-th piece in play in focus (``current``) and ``t = 0``; with
        persistency 0 all pieces move at once and the states come back unchanged."""
        out = np.array(states, dtype=np.float64)
        if self.params.persistency > 0:
            out[..., -2] = np.flatnonzero(self.active)[np.asarray(i, dtype=np.int64)]
            out[..., -1] = 0
        return out

    def as_state(self, values: Any, what: str = "state") -> np.ndarray:
        """A state ``[30]`` from 30 values, or from the 28 poses alone (then ``current`` is the first
        movable piece and ``t = 0``)."""
        state = np.asarray(values, dtype=np.float64).reshape(-1)
        if state.size == STATE_DIM - 2:
            state = np.concatenate([state, [self.movable[0], 0]])
        _check.check(state.size == STATE_DIM, f"{what} must have {STATE_DIM} values (or the "
                                              f"{STATE_DIM - 2} poses), got {state.size}")
        return state

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.zeros(STATE_DIM)
        high = np.tile([1.0, 1.0, 2.0, 1.0], geo.N_PIECES)
        high = np.concatenate([high, [geo.N_PIECES - 1, max(self.params.persistency - 1, 1)]])
        return low, high

    # --- dynamics --------------------------------------------------------------------------------
    def _deltas(self, actions: np.ndarray) -> np.ndarray:
        """Pose increments ``[..., 4]`` (dx, dy, dangle, toggle flip) of actions ``[..., dof]`` (A.2)."""
        prm = self.params
        out = np.zeros(actions.shape[:-1] + (POSE_DIM,))
        for dim, (size, step) in enumerate(((prm.x_size, prm.x_step), (prm.y_size, prm.y_step))):
            a = np.clip(actions[..., dim], -1.0, 1.0)
            out[..., dim] = to_steps(a, int(step)) / size if size > 1 else a / step
        if prm.rotate:
            a = np.clip(actions[..., 2], -1.0, 1.0)
            out[..., 2] = to_steps(a, int(prm.r_step)) / prm.r_size if prm.r_size > 1 else a / prm.r_step
        if prm.flip:
            out[..., 3] = to_flip(actions[..., 2 + int(prm.rotate)])
        return out

    @staticmethod
    def _apply(poses: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        new = poses + deltas
        new[..., 2] %= 2.0
        new[..., 3] = np.where(deltas[..., 3] > 0.5, 1.0 - poses[..., 3], poses[..., 3])
        return new

    def step(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        states = np.asarray(states, dtype=np.float64)
        actions = np.asarray(actions, dtype=np.float64)
        batch = states.shape[:-1]
        s = states.reshape(-1, STATE_DIM).copy()
        a = np.broadcast_to(actions, batch + actions.shape[-1:]).reshape(-1, self.action_dim)
        poses = s[:, :-2].reshape(-1, geo.N_PIECES, POSE_DIM)
        rows = np.arange(len(s))
        if self.params.persistency == 0:
            new = poses.copy()
            deltas = self._deltas(a.reshape(len(s), len(self.movable), self.dof))
            new[:, self.movable] = self._apply(poses[:, self.movable], deltas)
            verts = geo.piece_vertices(new)
            valid = self._all_free(verts)
            poses[valid] = new[valid]
        else:
            if self.params.selection == "agent":
                piece = self.movable[to_index(a[:, -1], len(self.movable))]
            else:
                piece = s[:, -2].astype(np.int64)
            new = self._apply(poses[rows, piece], self._deltas(a[:, :self.dof]))
            moved = geo.transform(geo.BASE_SHAPES[piece], new)  # [M, 4, 2]
            others = geo.piece_vertices(poses)  # [M, 7, 4, 2]
            hit = geo.overlaps(moved[:, None], others)  # [M, 7]
            hit[rows, piece] = False
            hit[:, ~self.active] = False
            valid = geo.inside_box(moved, CANVAS).all(-1) & ~hit.any(-1)
            poses[rows[valid], piece[valid]] = new[valid]
            if self.params.selection == "agent":
                s[:, -2], s[:, -1] = piece, 0
            else:
                t = s[:, -1] + 1
                done = t >= self.params.persistency
                s[:, -2] = np.where(done, self._next[piece], piece)
                s[:, -1] = np.where(done, 0, t)
        s[:, :-2] = poses.reshape(len(s), -1)
        return s.reshape(batch + (STATE_DIM,)), valid.reshape(batch)

    def _all_free(self, verts: np.ndarray) -> np.ndarray:
        """True where the active pieces ``[M, 7, 4, 2]`` are in the canvas and pairwise disjoint."""
        act = np.flatnonzero(self.active)
        v = verts[:, act]
        ok = geo.inside_box(v, CANVAS).all((-1, -2))
        i, j = np.triu_indices(len(act), 1)
        if len(i):
            ok &= ~geo.overlaps(v[:, i], v[:, j]).any(-1)
        return ok

    def reset(self, rng: np.random.Generator, n: int, max_tries: int = 1000) -> np.ndarray:
        """``n`` states from the initial layout with every marked piece moved to a random position.

        Positions are rejection-sampled (on the grid when discrete) until the piece is in the canvas,
        satisfies ``control_criteria`` for ``control_boundaries`` (if any), lies within
        ``max_reset_dist`` of its initial pivot (if set) and overlaps no piece placed so far;
        orientations are kept (REFERENCE "Tangram").
        """
        prm = self.params
        states = np.repeat(self.initial[None], n, axis=0)
        poses = states[:, :-2].reshape(n, geo.N_PIECES, POSE_DIM)
        placed = self.active & ~self.marked
        region = prm.control_boundaries or CANVAS
        for p in np.flatnonzero(self.marked):
            todo = np.arange(n)
            origin = self.initial[p * POSE_DIM:p * POSE_DIM + 2]
            for _ in range(max_tries):
                xy = np.stack([_sample_axis(rng, len(todo), region[0], region[2], prm.x_size),
                               _sample_axis(rng, len(todo), region[1], region[3], prm.y_size)], -1)
                cand = poses[todo, p].copy()
                cand[:, :2] = xy
                verts = geo.transform(geo.BASE_SHAPES[p], cand)
                ok = geo.inside_box(verts, CANVAS).all(-1)
                if prm.control_boundaries is not None:
                    ok &= geo.satisfies(verts[:, None].repeat(7, 1), prm.control_boundaries,
                                        prm.control_criteria)[:, p]
                if prm.max_reset_dist > 0:
                    ok &= np.linalg.norm(xy - origin, axis=-1) <= prm.max_reset_dist
                if placed.any():
                    others = geo.transform(geo.BASE_SHAPES[placed], poses[todo][:, placed])
                    ok &= ~geo.overlaps(verts[:, None], others).any(-1)
                poses[todo[ok], p] = cand[ok]
                todo = todo[~ok]
                if not len(todo):
                    break
            else:
                raise FlatplayError(f"Tangram: reset found no free position for {geo.PIECE_NAMES[p]} in "
                                    f"{max_tries} tries (control_boundaries or max_reset_dist too tight?)")
            placed[p] = True
        states[:, :-2] = poses.reshape(n, -1)
        return states

    # --- observation -----------------------------------------------------------------------------
    def observed(self, states: np.ndarray) -> np.ndarray:
        """The image depends only on the poses (of the active pieces)."""
        poses = np.asarray(states)[..., :-2].reshape(states.shape[:-1] + (geo.N_PIECES, POSE_DIM))
        return poses[..., self.active, :].reshape(states.shape[:-1] + (-1,))

    def vertices(self, states: np.ndarray) -> np.ndarray:
        """Padded vertices ``[..., 7, 4, 2]`` of all pieces (see :mod:`geometry`)."""
        states = np.asarray(states, dtype=np.float64)
        return geo.piece_vertices(states[..., :-2].reshape(states.shape[:-1] + (geo.N_PIECES, POSE_DIM)))

    def entities(self, states: np.ndarray, kind: str = "vertices") -> np.ndarray:
        """RaIR entities (2.25): ``"vertices"`` -> the true corners ``[..., 23, 2]`` of the active
        pieces (as the thesis author did); ``"pivots"`` -> the pivots ``[..., n_active, 2]``."""
        states = np.asarray(states, dtype=np.float64)
        if kind == "pivots":
            return states[..., :-2].reshape(states.shape[:-1] + (geo.N_PIECES, POSE_DIM))[..., self.active, :2]
        _check.check(kind == "vertices", f"entities kind must be 'vertices' or 'pivots', got {kind!r}")
        mask = geo.REAL_VERTEX & self.active[:, None]
        return self.vertices(states)[..., mask, :]

    def rair_defaults(self) -> dict[str, Any]:
        """Table C.2 for Tangram: precision 28 on the unit canvas, the 23 true corners as entities."""
        return {"precision": 28, "entities": "vertices"}

    def compactness(self, states: np.ndarray) -> np.ndarray:
        """``float64 [...]``: the area of the convex hull of the active pieces' corners over their
        total area, >= 1. The assembled square is 1 (the pieces fill their hull), a library figure
        1.2-1.8 (its outline has notches), a random arrangement of the reset distribution 3-12 (median
        7, 1000 resets): how much the arrangement has coalesced (the thesis's Figs. 3.26/3.27 "RaIR coalesces
        the arrangement", as a number)."""
        corners = self.entities(states, kind="vertices")
        flat = corners.reshape(-1, *corners.shape[-2:]).astype(np.float32)
        area = float(geo.polygon_areas(geo.BASE_SHAPES[self.active]).sum())
        hull = np.array([cv2.contourArea(cv2.convexHull(np.ascontiguousarray(c))) for c in flat], dtype=np.float64)
        return (hull / area).reshape(corners.shape[:-2])

    def info_for(self, state: np.ndarray, valid: bool) -> dict[str, Any]:
        """Adds ``vertices``: seven ``(k, 2)`` arrays in canvas coordinates, y up (empty for pieces
        not in ``pieces``)."""
        verts = self.vertices(np.asarray(state))
        return {"valid": valid,
                "vertices": [verts[p][geo.REAL_VERTEX[p]] if self.active[p] else np.zeros((0, 2))
                             for p in range(geo.N_PIECES)]}

    # --- closeness (3.1) and true creations ------------------------------------------------------
    def closeness_points(self, states: np.ndarray) -> np.ndarray:
        """The true corners ``[..., K, 2]`` of the pieces in play (K = 23 for all seven), piece by
        piece: the thesis's Tangram state, on which (3.1) and its epsilon were tuned."""
        return self.entities(states, kind="vertices")

    def closeness_groups(self) -> list[np.ndarray]:
        """The corners of each piece in play (a polygon, corners in order): its symmetric
        relabellings (square: 4 rotations, parallelogram: a half turn) look the same."""
        counts = geo.N_VERTICES[self.active]
        ends = np.cumsum(counts)
        return [np.arange(end - k, end) for k, end in zip(counts, ends)]

    def creation_state(self, name: str) -> np.ndarray:
        """The library figure ``name`` (:mod:`flatplay.figures`) as a state of this core."""
        return figure_state(name, self)

    def creation_categories(self, **options: Any) -> list[str]:
        """The categories of the library figures (the shipped library: the figure names)."""
        return figure_categories()

    def true_creations(self, rng: np.random.Generator, n: int, split: str = "heldout", *,
                       max_shift: float = 0.05, max_rotation: float = 0.1,
                       **options: Any) -> tuple[np.ndarray, list[str]]:
        """``n`` library figures: the figures in library order, then (past the library's size)
        rigidly moved copies of them in the same order (:func:`flatplay.figures.augment_figure`,
        shift up to ``max_shift`` canvas units, rotation up to ``max_rotation`` units of pi). The
        library has no training split, so ``split`` makes no difference."""
        n = _check.integer("n (number of creations)", n, 1)
        _check.choice("split", split, ("heldout", "train"))
        names = figure_names()
        _check.check(len(names) > 0, "the figure library is empty")
        picked = [names[k % len(names)] for k in range(n)]
        states = np.stack([figure_state(name, self) for name in picked])
        labels = [figure_category(name) for name in picked]
        for k in range(len(names), n):
            states[k] = augment_figure(states[k], rng, max_shift, max_rotation)
        return states, labels

    def pixel_vertices(self, states: np.ndarray) -> np.ndarray:
        """Integer pixel vertices ``int32 [M, 7, 4, 2]``: ``(x * W, (1 - y) * H)`` in the staging box
        (the whole canvas without one), rounded to the nearest pixel."""
        box = self.params.staging_boundaries or CANVAS
        size = self.params.image_size
        v = self.vertices(states).reshape(-1, geo.N_PIECES, 4, 2)
        px = (v[..., 0] - box[0]) / (box[2] - box[0]) * size
        py = (1.0 - (v[..., 1] - box[1]) / (box[3] - box[1])) * size
        return np.rint(np.stack([px, py], -1)).astype(np.int32)

    def drawn(self, states: np.ndarray) -> np.ndarray:
        """``[M, 7]`` which pieces appear in the image (active, and inside the staging box by
        ``staging_criteria`` when there is one; Fig. A.2)."""
        v = self.vertices(states).reshape(-1, geo.N_PIECES, 4, 2)
        show = np.broadcast_to(self.active, v.shape[:2])
        if self.params.staging_boundaries is not None:
            show = show & geo.satisfies(v, self.params.staging_boundaries, self.params.staging_criteria)
        return show

    def render(self, states: np.ndarray) -> np.ndarray:
        """uint8 images ``[..., S, S, 3]``: white background, filled pieces (no anti-aliasing).

        All vertices of the batch are mapped to pixels in one vectorised pass and drawn into one
        preallocated array; grayscale draws all pieces of an image in one ``fillPoly`` call.
        Options: ``mode="grayscale"`` (all black), ``texture`` (constant shading, Fig. 3.17),
        ``invert`` (255 - image), ``staging_boundaries`` (Fig. A.2).
        """
        states = np.asarray(states, dtype=np.float64)
        batch = states.shape[:-1]
        pts = self.pixel_vertices(states)
        show = self.drawn(states)
        size = self.params.image_size
        out = np.full((len(pts), size, size, 3), 255, dtype=np.uint8)
        pieces = [int(p) for p in np.flatnonzero(self.active)]
        every = bool(show.all())
        if self.params.mode == "grayscale":
            for img, poly, sh in zip(out, pts, show):
                cv2.fillPoly(img, list(poly[pieces] if every else poly[sh]), (0, 0, 0))
        else:
            colors = self._colors
            for img, poly, sh in zip(out, pts, show):
                for p in pieces:
                    if every or sh[p]:
                        cv2.fillConvexPoly(img, poly[p], colors[p])
        if self._shade is not None:
            piece_px = (out != 255).any(-1, keepdims=True)
            shaded = np.rint(out * (1.0 - self._shade) + 255.0 * self._shade).astype(np.uint8)
            out = np.where(piece_px, shaded, out)
        if self.params.invert:
            np.subtract(255, out, out=out)
        return out.reshape(batch + (size, size, 3))


def _sample_axis(rng: np.random.Generator, n: int, lo: float, hi: float, size: int) -> np.ndarray:
    """Uniform positions in [lo, hi]: continuous for size 1, else on the grid k / size."""
    if size == 1:
        return rng.uniform(lo, hi, n)
    k = rng.integers(int(np.ceil(lo * size - 1e-9)), int(np.floor(hi * size + 1e-9)) + 1, n)
    return k / size


def _shading(size: int) -> np.ndarray:
    """Constant shading (Fig. 3.17): a fixed diagonal light gradient ``[S, S, 1]`` blended into the
    pieces, from 0 (bottom left) to 0.45 towards white (top right)."""
    u = np.linspace(0.0, 1.0, size)
    grad = (u[None, :] + u[::-1, None]) / 2  # x to the right, y up
    return (0.45 * grad)[..., None]


TangramEnv = make_env_class(TangramCore, "TangramEnv")
