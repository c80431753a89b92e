"""ShapeGridWorld: "on" pixels moved around a discrete grid (Section 2.6.1, Appendix A.1).

The environment of Sancaktar et al. (2023) with the thesis's additions (Tables A.1 and A.2): ``n_pixels``
objects, each on an integer cell of a ``width x height`` grid, drawn as a circle or square of
``size`` pixels. The core is pure and batched (:class:`flatplay.envs.core.EnvCore`); everything is
numpy over leading batch dimensions.

State vector ``[..., D]`` (float64, integer-valued)::

    [x_1, y_1, ..., x_n, y_n, (g_1, ..., g_n if color), current, t]

``x`` is the column from the left, ``y`` the row from the top, ``g`` the grey value in (0, 1] of each
object (``color=True`` only), ``current`` the object in focus and ``t`` how many steps it has been
moved so far (Table A.1: S in N^(2 n_e + 2)). With ``persistency=0`` (all objects at once) ``current``
and ``t`` stay 0; they are kept so that every configuration has the same layout.

Actions (Table A.1 / A.2), every entry in [-1, 1], mapped to integer steps in [-step, step] by
:func:`flatplay.envs.actions.to_steps`:

* ``persistency=k >= 1``: ``[dx, dy]`` for the object in focus; it stays in focus for ``k`` steps,
  then focus passes round robin to the next controllable object. With ``selection="agent"`` a third
  entry picks the controllable object to move (:func:`flatplay.envs.actions.to_index`) and
  ``current`` records it (``t`` stays 0).
* ``persistency=0``: ``[dx_1, dy_1, ..., dx_n, dy_n]``, all objects at once (A in [-1, 1]^(2 n_e)).

Moves jump: only the target cell matters. A move that leaves the grid or lands on an occupied cell
is rejected whole (the object stays). All-at-once rule (persistency 0): moves off the grid are
rejected; then, repeatedly, every moved object whose target cell is also claimed by another object
(moving or not) goes back to its own cell, until no cell is shared. So objects may follow one
another into cells that are being vacated, and two objects may swap; objects never share a cell.
``valid`` is False if any requested move was rejected.

Reset: without ``initial_cells`` every reset draws ``n_pixels`` distinct cells uniformly at random
(``max_reset_dist`` needs an original position and is then unused). With ``initial_cells`` (e.g. a
registered digit, :mod:`flatplay.registration`) the marked objects (all objects, or those inside
``control_boundaries`` in the initial arrangement) are re-placed one after another at a uniformly
drawn free cell at most ``max_reset_dist`` cells away from their original cell in each axis
(Chebyshev distance; -1: anywhere on the grid); unmarked objects keep their cells. If no free cell
is left in an object's window (a crowded grid) it takes a random free cell anywhere.
``control="limited"`` lets the agent move only the marked objects.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from flatplay.data.grid import source_categories, split_cells
from flatplay.envs.actions import to_index, to_steps
from flatplay.envs.core import EnvCore
from flatplay.envs.gym import make_env_class
from flatplay.envs.params import Checker

_check = Checker("ShapeGridWorld")
_fail = _check.fail
STRAY_RADIUS = 3  # ShapeGridCore.stray_cells: a lit cell with no other within 3 cells (Chebyshev) is stray
_int = _check.integer
_bool = _check.boolean
_choice = _check.choice


@dataclasses.dataclass(frozen=True)
class ShapeGridParams:
    """Every parameter of Tables A.1 and A.2, plus the initial arrangement used by the reset.

    Defaults are the thesis's best values, except ``size`` = 8 px so that 28 cells render at 224 px,
    CLIP's input size (Table A.1 lists 7; pass ``size=7`` for it).
    """

    width: int = 28                      # Table A.1
    height: int = 28                     # Table A.1
    n_pixels: int = 20                   # Table A.1: n_e "on" pixels
    shape: str = "circle"                # Table A.1: "circle" | "square"
    size: int = 8                        # Table A.1: px per cell
    persistency: int = 1                 # Table A.1/A.2: k >= 1 steps per object, 0 = all at once
    step_x: int = 7                      # Table A.2
    step_y: int = 7                      # Table A.2
    color: bool = False                  # Table A.2: grey values per pixel
    invert: bool = True                  # Table A.2: black on white
    control_boundaries: tuple[int, int, int, int] | None = None  # Table A.2: (x0, y0, x1, y1), inclusive
    control: str = "all"                 # Table A.2: "all" | "limited"
    max_reset_dist: int = 5              # Table A.2: -1 = no limit
    selection: str = "round_robin"       # "round_robin" | "agent" (docs/INTERFACES.md)
    initial_cells: tuple[tuple[int, int], ...] | None = None  # original arrangement [(x, y), ...]
    initial_values: tuple[float, ...] | None = None           # its grey values (color=True)
    grey_min: float = 0.25               # random resets draw grey values in [grey_min, 1]

    def __post_init__(self) -> None:
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        put("width", _int("width", self.width, 1))
        put("height", _int("height", self.height, 1))
        put("n_pixels", _int("n_pixels", self.n_pixels, 1))
        n_cells = self.width * self.height
        if self.n_pixels > n_cells:
            _fail(f"n_pixels must be <= width*height ({n_cells}), got {self.n_pixels}")
        put("shape", _choice("shape", self.shape, ("circle", "square")))
        put("size", _int("size", self.size, 1))
        put("persistency", _int("persistency", self.persistency, 0))
        put("step_x", _int("step_x", self.step_x, 1))
        put("step_y", _int("step_y", self.step_y, 1))
        put("color", _bool("color", self.color))
        put("invert", _bool("invert", self.invert))
        put("control", _choice("control", self.control, ("all", "limited")))
        put("max_reset_dist", _int("max_reset_dist", self.max_reset_dist, -1))
        put("selection", _choice("selection", self.selection, ("round_robin", "agent")))
        if self.selection == "agent" and self.persistency == 0:
            _fail("selection='agent' needs persistency >= 1 (persistency 0 moves all objects at once)")
        if not isinstance(self.grey_min, (int, float)) or not 0.0 < float(self.grey_min) <= 1.0:
            _fail(f"grey_min must lie in (0, 1], got {self.grey_min!r}")
        put("grey_min", float(self.grey_min))
        self._check_initial()
        self._check_boundaries()

    def _check_initial(self) -> None:
        if self.initial_cells is None:
            if self.initial_values is not None:
                _fail("initial_values needs initial_cells")
            return
        cells = np.asarray(self.initial_cells)
        if cells.ndim != 2 or cells.shape[1] != 2 or not np.issubdtype(cells.dtype, np.number) \
                or not np.all(cells == np.round(cells)):
            _fail(f"initial_cells must be a list of integer (x, y) pairs, got shape {cells.shape}")
        if len(cells) != self.n_pixels:
            _fail(f"initial_cells must hold n_pixels ({self.n_pixels}) cells, got {len(cells)}")
        cells = cells.astype(np.int64)
        if not _inside(cells, self.width, self.height).all():
            _fail(f"initial_cells must lie inside the {self.width}x{self.height} grid")
        if len(np.unique(cells[:, 1] * self.width + cells[:, 0])) != len(cells):
            _fail("initial_cells must not put two objects on one cell")
        object.__setattr__(self, "initial_cells", tuple((int(x), int(y)) for x, y in cells))
        if self.initial_values is not None:
            values = np.asarray(self.initial_values, dtype=np.float64)
            if values.shape != (self.n_pixels,) or not np.all((values > 0) & (values <= 1)):
                _fail(f"initial_values must be n_pixels ({self.n_pixels}) grey values in (0, 1]")
            object.__setattr__(self, "initial_values", tuple(float(v) for v in values))

    def _check_boundaries(self) -> None:
        box = self.control_boundaries
        if box is None:
            return
        if len(box) != 4 or any(isinstance(v, (bool, np.bool_)) or float(v) != int(v) for v in box):
            _fail(f"control_boundaries must be four integers (x0, y0, x1, y1), got {box!r}")
        x0, y0, x1, y1 = (int(v) for v in box)
        if not (0 <= x0 <= x1 < self.width and 0 <= y0 <= y1 < self.height):
            _fail(f"control_boundaries must satisfy 0 <= x0 <= x1 < width and 0 <= y0 <= y1 < height, got {box!r}")
        if self.initial_cells is None:
            _fail("control_boundaries marks objects of the initial arrangement, so it needs initial_cells")
        object.__setattr__(self, "control_boundaries", (x0, y0, x1, y1))
        if self.control == "limited" and not self.marked().any():
            _fail(f"control='limited' with control_boundaries {box!r} leaves no object to move")

    def marked(self) -> np.ndarray:
        """bool [n]: objects inside ``control_boundaries`` in the initial arrangement (Table A.2);
        all objects when there are no boundaries."""
        if self.control_boundaries is None:
            return np.ones(self.n_pixels, dtype=bool)
        x0, y0, x1, y1 = self.control_boundaries
        cells = np.asarray(self.initial_cells)
        return (cells[:, 0] >= x0) & (cells[:, 0] <= x1) & (cells[:, 1] >= y0) & (cells[:, 1] <= y1)


def _inside(cells: np.ndarray, width: int, height: int) -> np.ndarray:
    """bool [...]: which integer cells ``[..., 2]`` lie on the grid."""
    return (cells[..., 0] >= 0) & (cells[..., 0] < width) & (cells[..., 1] >= 0) & (cells[..., 1] < height)


def _shared(ids: np.ndarray) -> np.ndarray:
    """bool [N, n]: which entries of each row of ``ids [N, n]`` occur more than once in that row."""
    order = np.argsort(ids, axis=1, kind="stable")
    srt = np.take_along_axis(ids, order, axis=1)
    same = srt[:, 1:] == srt[:, :-1]
    dup_sorted = np.zeros(ids.shape, dtype=bool)
    dup_sorted[:, 1:] |= same
    dup_sorted[:, :-1] |= same
    dup = np.empty_like(dup_sorted)
    np.put_along_axis(dup, order, dup_sorted, axis=1)
    return dup


class ShapeGridCore(EnvCore):
    """ShapeGridWorld (Section 2.6.1, Tables A.1 and A.2) as a pure batched core.

    Observation vector (Gymnasium) = state, float64 ``[D]``::

        [x_1, y_1, ..., x_n, y_n, (g_1, ..., g_n if color), current, t]

    x = column from the left in [0, width-1], y = row from the top in [0, height-1], g = grey value in
    (0, 1] (only with ``color=True``), current = index of the object in focus, t = steps it has been
    moved (0 <= t < persistency; both stay 0 with persistency 0 and t stays 0 with selection="agent").
    Actions: ``[dx, dy]`` (+ an object picker with selection="agent"), or ``[dx_1, dy_1, ...]`` for all
    objects with persistency 0, each in [-1, 1] -> integer steps in [-step_x, step_x] / [-step_y, step_y].
    Rendered image: uint8 ``[height*size, width*size, 3]``. ``info["valid"]``: whether the last move
    was applied; ``info["current"]``: the object in focus.
    """

    name: ClassVar[str] = "shapegrid"
    title: ClassVar[str] = "ShapeGridWorld"
    render_params: ClassVar[tuple[str, ...]] = ("width", "height", "shape", "size", "color", "invert")
    params_cls: ClassVar[type] = ShapeGridParams

    def __init__(self, params: ShapeGridParams | None = None, **overrides: Any):
        super().__init__(params, **overrides)
        p = self.params
        self.n = p.n_pixels
        self._marked = p.marked()
        self._controllable = self._marked if p.control == "limited" else np.ones(self.n, dtype=bool)
        self._ctrl = np.flatnonzero(self._controllable)
        # next object in focus after object i (round robin over the controllable objects)
        nxt = np.searchsorted(self._ctrl, np.arange(self.n), side="right")
        self._next = self._ctrl[nxt % len(self._ctrl)]
        self._sprite = self._make_sprite()
        bg = 255 if p.invert else 0
        self._stamp = np.where(self._sprite[:, :, None], 255 - bg, bg).astype(np.uint8)  # [s, s, 3]

    # --- sizes -----------------------------------------------------------------------------------
    @property
    def state_dim(self) -> int:
        return 2 * self.n + (self.n if self.params.color else 0) + 2

    @property
    def action_dim(self) -> int:
        p = self.params
        if p.persistency == 0:
            return 2 * self.n
        return 3 if p.selection == "agent" else 2

    @property
    def image_shape(self) -> tuple[int, int, int]:
        p = self.params
        return (p.height * p.size, p.width * p.size, 3)

    @property
    def n_objects(self) -> int:
        """n_pixels, the number of objects."""
        return self.n

    @property
    def controllable(self) -> np.ndarray:
        """bool [n]: the objects the agent may move (Table A.2 ``control``)."""
        return self._controllable.copy()

    # --- state layout ----------------------------------------------------------------------------
    def cells(self, states: np.ndarray) -> np.ndarray:
        """int64 cells ``[..., n, 2]`` (x, y) of ``states [..., D]``."""
        states = np.asarray(states, dtype=np.float64)
        return np.rint(states[..., : 2 * self.n]).astype(np.int64).reshape(states.shape[:-1] + (self.n, 2))

    def values(self, states: np.ndarray) -> np.ndarray | None:
        """Grey values ``[..., n]`` with ``color=True``, else None."""
        if not self.params.color:
            return None
        return np.asarray(states, dtype=np.float64)[..., 2 * self.n: 3 * self.n]

    def _pack(self, cells: np.ndarray, values: np.ndarray | None, current: np.ndarray,
              t: np.ndarray) -> np.ndarray:
        parts = [cells.reshape(cells.shape[:-2] + (2 * self.n,)).astype(np.float64)]
        if self.params.color:
            parts.append(np.asarray(values, dtype=np.float64))
        parts += [np.asarray(current, dtype=np.float64)[..., None], np.asarray(t, dtype=np.float64)[..., None]]
        return np.concatenate(parts, axis=-1)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        low = np.zeros(self.state_dim)
        high = np.tile([p.width - 1.0, p.height - 1.0], self.n)
        if p.color:
            high = np.concatenate([high, np.ones(self.n)])
        last_current = 0.0 if p.persistency == 0 else self.n - 1.0
        last_t = 0.0 if p.persistency == 0 or p.selection == "agent" else p.persistency - 1.0
        high = np.concatenate([high, [last_current, last_t]])
        # dimensions that cannot change (t with persistency 1, ...) get [0, 1]: still a true bound,
        # and Gymnasium warns about a Box whose low equals its high
        return low, np.maximum(high, low + 1.0)

    def _fresh_focus(self, batch: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        first = 0 if self.params.persistency == 0 else self._ctrl[0]
        return np.full(batch, first, dtype=np.int64), np.zeros(batch, dtype=np.int64)

    def focus(self, states: np.ndarray, i: Any) -> np.ndarray:
        """States with object ``i`` in focus (``current = i``) and ``t = 0``; with persistency 0 every
        object moves at once and the states come back unchanged (``current``, ``t`` stay 0)."""
        out = np.array(states, dtype=np.float64)
        if self.params.persistency > 0:
            out[..., -2] = i
            out[..., -1] = 0
        return out

    # --- reset -----------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n initial states (the reset rule is in the module docstring; Table A.2 max_reset_dist)."""
        p = self.params
        n = _int("n (number of states)", n, 0)
        if p.initial_cells is None:
            cells = self._random_cells(rng, n, np.zeros((n, p.height * p.width), dtype=bool), self.n)
            values = rng.uniform(p.grey_min, 1.0, size=(n, self.n)) if p.color else None
        else:
            cells = self._perturbed_cells(rng, n)
            init = p.initial_values if p.initial_values is not None else np.ones(self.n)
            values = np.broadcast_to(np.asarray(init), (n, self.n)) if p.color else None
        current, t = self._fresh_focus((n,))
        return self._pack(cells, values, current, t)

    def _random_cells(self, rng: np.random.Generator, n: int, occupied: np.ndarray, k: int) -> np.ndarray:
        """k distinct free cells ``[n, k, 2]`` per row of ``occupied [n, H*W]``, uniformly at random."""
        keys = rng.random(occupied.shape)
        keys[occupied] = -1.0
        ids = np.argsort(-keys, axis=1, kind="stable")[:, :k]
        return np.stack([ids % self.params.width, ids // self.params.width], axis=-1)

    def _perturbed_cells(self, rng: np.random.Generator, n: int) -> np.ndarray:
        p = self.params
        base = np.asarray(p.initial_cells, dtype=np.int64)
        cells = np.broadcast_to(base, (n, self.n, 2)).copy()
        occupied = np.zeros((n, p.height * p.width), dtype=bool)
        occupied[:, base[~self._marked, 1] * p.width + base[~self._marked, 0]] = True
        rows = np.arange(n)
        all_ids = np.arange(p.height * p.width)
        for j in np.flatnonzero(self._marked):
            if p.max_reset_dist < 0:
                window = all_ids
            else:
                d = np.arange(-p.max_reset_dist, p.max_reset_dist + 1)
                cand = base[j] + np.stack(np.meshgrid(d, d, indexing="ij"), axis=-1).reshape(-1, 2)
                cand = cand[_inside(cand, p.width, p.height)]
                window = cand[:, 1] * p.width + cand[:, 0]
            keys = rng.random((n, len(window)))
            free = ~occupied[:, window]
            keys[~free] = -1.0
            chosen = window[np.argmax(keys, axis=1)]
            stuck = ~free.any(axis=1)
            if stuck.any():  # nothing free in the window: any free cell on the grid
                anywhere = self._random_cells(rng, int(stuck.sum()), occupied[stuck], 1)[:, 0]
                chosen[stuck] = anywhere[:, 1] * p.width + anywhere[:, 0]
            cells[:, j] = np.stack([chosen % p.width, chosen // p.width], axis=-1)
            occupied[rows, chosen] = True
        return cells

    def state_from_cells(self, cells: np.ndarray, rng: np.random.Generator | None = None,
                         values: np.ndarray | None = None) -> np.ndarray:
        """States ``[..., D]`` with objects on ``cells [..., m, 2]`` (x, y), m <= n_pixels.

        The remaining ``n_pixels - m`` objects go to random free cells drawn with ``rng`` (needed
        then). ``values [..., m]`` are grey values (default 1; used with ``color=True``; the extra
        objects get 1). Focus starts on the first controllable object.
        """
        p = self.params
        cells = np.asarray(cells)
        if cells.ndim < 2 or cells.shape[-1] != 2:
            _fail(f"cells must have shape [..., m, 2], got {cells.shape}")
        batch, m = cells.shape[:-2], cells.shape[-2]
        if m > self.n:
            _fail(f"cells holds {m} objects but n_pixels is {self.n}")
        flat = np.rint(cells).astype(np.int64).reshape(-1, m, 2)
        if not _inside(flat, p.width, p.height).all():
            _fail(f"cells must lie inside the {p.width}x{p.height} grid")
        ids = flat[..., 1] * p.width + flat[..., 0]
        if m > 1 and _shared(ids).any():
            _fail("cells must not put two objects on one cell")
        if m < self.n:
            if rng is None:
                _fail(f"{m} cells for {self.n} objects: pass rng to place the rest")
            occupied = np.zeros((len(flat), p.height * p.width), dtype=bool)
            np.put_along_axis(occupied, ids, True, axis=1)
            flat = np.concatenate([flat, self._random_cells(rng, len(flat), occupied, self.n - m)], axis=1)
        vals = None
        if p.color:
            vals = np.ones((len(flat), self.n))
            if values is not None:
                vals[:, :m] = np.asarray(values, dtype=np.float64).reshape(-1, m)
        current, t = self._fresh_focus((len(flat),))
        return self._pack(flat, vals, current, t).reshape(batch + (self.state_dim,))

    # --- dynamics --------------------------------------------------------------------------------
    def step(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply ``actions [..., A]`` (Tables A.1, A.2); rejected moves leave the object in place."""
        states = np.asarray(states, dtype=np.float64)
        batch = states.shape[:-1]
        if states.shape[-1:] != (self.state_dim,):
            _fail(f"states must have shape [..., {self.state_dim}], got {states.shape}")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape[-1:] != (self.action_dim,):
            _fail(f"actions must have shape [..., {self.action_dim}], got {actions.shape}")
        s = states.reshape(-1, self.state_dim)
        a = np.broadcast_to(actions, batch + (self.action_dim,)).reshape(-1, self.action_dim)
        cells = self.cells(s)
        current, t = s[:, -2].astype(np.int64), s[:, -1].astype(np.int64)
        if self.params.persistency == 0:
            cells, valid = self._move_all(cells, a)
        else:
            cells, valid, current, t = self._move_one(cells, a, current, t)
        out = self._pack(cells, self.values(s), current, t)
        return out.reshape(batch + (self.state_dim,)), valid.reshape(batch)

    def _move_one(self, cells, a, current, t):
        """persistency k >= 1: move one object; focus passes on after k steps (Table A.1)."""
        p = self.params
        rows = np.arange(len(cells))
        if p.selection == "agent":
            obj = self._ctrl[to_index(a[:, 2], len(self._ctrl))]
        else:
            obj = current
        delta = np.stack([to_steps(a[:, 0], p.step_x), to_steps(a[:, 1], p.step_y)], axis=-1)
        target = cells[rows, obj] + delta
        hit = (cells == target[:, None, :]).all(axis=-1)
        hit[rows, obj] = False  # a zero move lands on the object's own cell
        valid = _inside(target, p.width, p.height) & ~hit.any(axis=1) & self._controllable[obj]
        cells = cells.copy()
        cells[rows[valid], obj[valid]] = target[valid]
        if p.selection == "agent":
            return cells, valid, obj, np.zeros_like(t)
        t = t + 1
        done = t >= p.persistency
        return cells, valid, np.where(done, self._next[obj], obj), np.where(done, 0, t)

    def _move_all(self, cells, a):
        """persistency 0: all objects at once; conflicts resolved as in the module docstring (A.2)."""
        p = self.params
        delta = np.stack([to_steps(a[:, 0::2], p.step_x), to_steps(a[:, 1::2], p.step_y)], axis=-1)
        delta[:, ~self._controllable] = 0
        target = cells + delta
        moved = (delta != 0).any(axis=-1)
        applied = moved & _inside(target, p.width, p.height)
        pos = np.where(applied[..., None], target, cells)
        for _ in range(self.n):  # each round sends at least one object back, so n rounds suffice
            clash = _shared(pos[..., 1] * p.width + pos[..., 0]) & applied
            if not clash.any():
                break
            pos[clash] = cells[clash]
            applied &= ~clash
        return pos, (applied == moved).all(axis=1)

    # --- observation -----------------------------------------------------------------------------
    def _make_sprite(self) -> np.ndarray:
        """bool [size, size]: the pixels of one cell covered by its object (circle of radius size/2
        through the pixel centres, or the full square)."""
        s = self.params.size
        if self.params.shape == "square":
            return np.ones((s, s), dtype=bool)
        c = (np.arange(s) + 0.5) - s / 2.0
        return c[:, None] ** 2 + c[None, :] ** 2 <= (s / 2.0) ** 2

    def render(self, states: np.ndarray) -> np.ndarray:
        """uint8 images ``[..., height*size, width*size, 3]`` (Table A.1/A.2: shape, size, color, invert)."""
        states = np.asarray(states, dtype=np.float64)
        return self.render_cells(self.cells(states), self.values(states))

    def render_cells(self, cells: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
        """Draw any cells ``[..., n, 2]`` (int, -1 = absent) with grey ``values [..., n]`` (default 1).

        White objects on black, or black on white with ``invert``; grey value g is drawn at
        round(255 g) before inversion. Batched: the background is filled once and a precomputed
        cell sprite is stamped into every occupied cell with one numpy index assignment (Section F.1's
        aim, without a per-image drawing loop).
        """
        p = self.params
        cells = np.asarray(cells)
        batch, n = cells.shape[:-2], cells.shape[-2]
        flat = np.rint(cells).astype(np.int64).reshape(-1, n, 2)
        present = (flat >= 0).all(axis=-1)
        if not _inside(flat[present], p.width, p.height).all():
            _fail(f"cells to render must lie inside the {p.width}x{p.height} grid")
        s, bg = p.size, (255 if p.invert else 0)
        out = np.full((len(flat), p.height, s, p.width, s, 3), bg, dtype=np.uint8)
        b, j = np.nonzero(present)
        x, y = flat[b, j, 0], flat[b, j, 1]
        if values is None:
            out[b, y, :, x, :] = self._stamp
        else:
            sprite = self._sprite[:, :, None]
            level = np.rint(255.0 * np.clip(np.asarray(values, dtype=np.float64).reshape(-1, n)[b, j], 0, 1))
            level = (255.0 - level) if p.invert else level
            out[b, y, :, x, :] = np.where(sprite[None], level[:, None, None, None], bg).astype(np.uint8)
        return out.reshape(batch + self.image_shape)

    def block_sums(self, states: np.ndarray, kh: int, kw: int) -> np.ndarray:
        """Integer sums over every ``kh x kw`` pixel block of the render and its 3 channels,
        ``int32 [..., height*size/kh, width*size/kw]``, computed from the cells without drawing.

        Equal in value to :func:`flatplay.scorers.preprocess.block_sums` of :meth:`render` (the
        cells are the pixels: with ``kh = kw = size`` it is one sum per cell, what a flatnet on the
        28 x 28 grid reads, :meth:`flatplay.scorers.flatnet.FlatnetScorer.state_logits`). Blocks
        and cells need not align: both are tiled by ``gcd(size, k)``-pixel sub-blocks whose sprite
        coverage is counted once. The image sides must be multiples of ``kh`` and ``kw``.
        """
        p = self.params
        img_h, img_w = self.image_shape[:2]
        for name, k, side in (("kh", kh, img_h), ("kw", kw, img_w)):
            if not (isinstance(k, (int, np.integer)) and k >= 1 and side % k == 0):
                _fail(f"block_sums: {name} must be a positive divisor of the image side {side}, got {k!r}")
        states = np.asarray(states, dtype=np.float64)
        batch = states.shape[:-1]
        cells = self.cells(states).reshape(-1, self.n, 2)
        if not _inside(cells, p.width, p.height).all():
            _fail(f"cells to render must lie inside the {p.width}x{p.height} grid")
        s, bg = p.size, (255 if p.invert else 0)
        gh, gw = math.gcd(s, int(kh)), math.gcd(s, int(kw))  # sub-blocks tiling both cells and blocks
        qh, qw = s // gh, s // gw  # sub-blocks per cell side
        area = gh * gw
        covered = self._sprite.reshape(qh, gh, qw, gw).sum(axis=(1, 3), dtype=np.int32)  # [qh, qw]
        fine = np.full((len(cells), p.height, qh, p.width, qw), 3 * area * bg, dtype=np.int32)
        b = np.repeat(np.arange(len(cells)), self.n)
        x, y = cells[..., 0].ravel(), cells[..., 1].ravel()
        values = self.values(states)
        if values is None:
            fine[b, y, :, x, :] = 3 * (covered * (255 - bg) + (area - covered) * bg)
        else:  # the grey levels exactly as render_cells draws them
            level = np.rint(255.0 * np.clip(values.reshape(-1), 0, 1)).astype(np.int32)
            level = (255 - level) if p.invert else level
            fine[b, y, :, x, :] = 3 * (covered[None] * level[:, None, None] + (area - covered)[None] * bg)
        ph, pw = int(kh) // gh, int(kw) // gw  # sub-blocks per block side
        out = fine.reshape(len(cells), p.height * qh // ph, ph, p.width * qw // pw, pw)
        out = out[:, :, 0, :, 0] if ph == pw == 1 else out.sum(axis=(2, 4), dtype=np.int32)
        return out.reshape(batch + out.shape[1:])

    def entities(self, states: np.ndarray, kind: str | None = None) -> np.ndarray:
        """Cells ``[..., n, 2]`` (float) as the RaIR entities (2.25)-(2.28)."""
        if kind not in (None, "cells"):
            _fail(f"entities kind must be 'cells', got {kind!r}")
        return self.cells(states).astype(np.float64)

    def stray_cells(self, states: np.ndarray, radius: int = STRAY_RADIUS) -> np.ndarray:
        """``int64 [...]``: the lit cells of ``states [..., D]`` that no other lit cell comes within
        ``radius`` cells of (Chebyshev distance, so ``radius`` 3 leaves up to two empty cells between
        neighbours of a stroke): the "random pixels" of the thesis's Section 3.5.2 ("neater with fewer
        random pixels"), as a count. Pixels sharing a cell count as one lit cell.

        Calibrated on the default grid (28 x 28, 20 pixels; 1000 states each): with ``radius`` 3 about
        5 % of the lit cells of registered MNIST digits (``true_creations``, held-out split) are stray
        (1.0 per digit) and 35 % of a random arrangement's (7.1); radius 2 would call half of a digit's
        cells stray (51 %, random 58 %), radius 4 hardly any digit cell but fewer random ones (0.2 %, 19 %). tests/test_section35.py pins counts on hand-made states."""
        return self.stray_objects(states, radius).sum(-1).astype(np.int64)

    def stray_objects(self, states: np.ndarray, radius: int = STRAY_RADIUS) -> np.ndarray:
        """``bool [..., n]``: which objects of ``states [..., D]`` are the stray cells that
        :meth:`stray_cells` counts (of pixels sharing a cell, only the first)."""
        if not (isinstance(radius, (int, np.integer)) and not isinstance(radius, bool) and radius >= 1):
            _fail(f"stray_cells: radius must be an integer >= 1, got {radius!r}")
        cells = self.cells(states)                                         # [..., n, 2]
        d = np.abs(cells[..., :, None, :] - cells[..., None, :, :]).max(-1)  # [..., n, n] Chebyshev
        same = d == 0
        nearest = np.where(same, np.iinfo(np.int64).max, d).min(-1)        # nearest other lit cell
        first = ~np.tril(same, k=-1).any(-1)                               # one pixel per lit cell
        return (nearest > int(radius)) & first

    def observed(self, states: np.ndarray) -> np.ndarray:
        """What the image depends on, canonically ordered: the sorted cell ids (and their grey values),
        so that states that differ only in object order or focus share a key."""
        p = self.params
        cells = self.cells(states)
        ids = cells[..., 1] * p.width + cells[..., 0]
        order = np.argsort(ids, axis=-1, kind="stable")
        obs = np.take_along_axis(ids, order, axis=-1).astype(np.float64)
        if p.color:
            obs = np.concatenate([obs, np.take_along_axis(self.values(states), order, axis=-1)], axis=-1)
        return obs

    def info_for(self, state: np.ndarray, valid: bool) -> dict[str, Any]:
        return {"valid": valid, "current": int(np.asarray(state)[-2])}

    # --- true creations --------------------------------------------------------------------------
    def creation_categories(self, source: str = "digits", **options: Any) -> list[str]:
        """The classes of the labelled ``source`` (``"digits"``, ``"mnist:PATH"``: 0-9; ``"glyphs"``)."""
        return source_categories(source)

    def true_creations(self, rng: np.random.Generator, n: int, split: str = "heldout", *, source: str = "digits",
                       val_fraction: float = 0.2, split_seed: int = 0, threshold_ratio: float = 0.0,
                       skeletonize: bool = False, **options: Any) -> tuple[np.ndarray, list[str]]:
        """Registered images of ``source`` (A.1.1) as states: ``min(n, N)`` of the ``split`` picked
        with ``rng`` (in index order), each lit cell an object and the remaining objects on random
        free cells (:meth:`state_from_cells`). ``"heldout"`` is the validation part of the split
        training uses (:func:`flatplay.data.grid.split_cells`), so a model never trained on them."""
        n = _int("n (number of creations)", n, 1)
        cells, values, names = split_cells(self, split, source=source, val_fraction=val_fraction,
                                           split_seed=split_seed, threshold_ratio=threshold_ratio,
                                           skeletonize=skeletonize)
        pick = np.sort(rng.choice(len(names), size=min(n, len(names)), replace=False))
        states = []
        for i in pick:
            present = cells[i, :, 0] >= 0
            v = values[i][present] if self.params.color else None
            states.append(self.state_from_cells(cells[i][present], rng=rng, values=v))
        return np.stack(states).astype(np.float64), [names[i] for i in pick]


ShapeGridWorldEnv = make_env_class(ShapeGridCore, "ShapeGridWorldEnv")
ShapeGridWorldEnv.__doc__ = (
    "Gymnasium ShapeGridWorld (``flatplay/ShapeGridWorld-v0``), a thin wrapper over ShapeGridCore.\n\n"
    "``gymnasium.make('flatplay/ShapeGridWorld-v0', **ShapeGridParams fields, render_mode='rgb_array')``.\n"
    "Observation: float64 [D] = [x_1, y_1, ..., x_n, y_n, (g_1..g_n if color), current, t] (see\n"
    "ShapeGridCore). Action: Box(-1, 1, [A]). Reward 0 (free-play rewards come from the planner).\n"
    "info: {'valid': whether the move was applied, 'current': object in focus}.\n\n" + ShapeGridCore.__doc__
)
