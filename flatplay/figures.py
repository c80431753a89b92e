"""The library of named Tangram figures (targets for the closeness reward (3.1), true positives, data).

Figures live in the package data file ``flatplay/data/files/figures.json`` as seven piece poses
``(x, y, angle, flipped)`` each (the order of :data:`flatplay.envs.geometry.PIECE_NAMES`; angle in
units of pi). They were designed on a lattice of 1/16 canvas units with every piece at a multiple of
45 degrees and snapped to exact poses with :func:`flatplay.envs.geometry.pose_from_vertices`; the
tests check that every figure lies in the canvas and is overlap-free. :func:`lattice_figure` finds
the pieces' poses for a silhouette drawn on the pieces' own lattice, and ``$FLATPLAY_FIGURES`` names
another library file for everything that reads the library (training data, the judge, closeness
targets): ``scripts/lattice_figures.py`` writes one with figures added.
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from flatplay.envs import geometry as geo
from flatplay.errors import ConfigError

FIGURES_FILE = Path(__file__).parent / "data" / "files" / "figures.json"
FIGURES_ENV = "FLATPLAY_FIGURES"  # another library file in the same format (e.g. scripts/lattice_figures.py's)


def library_file() -> Path:
    """The library file in use: ``$FLATPLAY_FIGURES`` when set, else the shipped one."""
    return Path(os.environ.get(FIGURES_ENV) or FIGURES_FILE)


@functools.lru_cache(maxsize=4)
def read_library(path: Path) -> dict[str, Any]:
    """The figures (name -> entry) of the library file ``path``; one ConfigError line if it cannot
    be read or is no figure library."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise ConfigError(f"cannot read the figure library {path} ({FIGURES_ENV}): {e}") from None
    figures = data.get("figures") if isinstance(data, dict) else None
    if not isinstance(data, dict) or data.get("format") != "flatplay-tangram-figures" or not isinstance(figures, dict) \
            or not figures or any(not isinstance(v, dict) or np.shape(v.get("poses")) != (7, 4) for v in figures.values()):
        raise ConfigError(f"{path} is not a flatplay figure library (format flatplay-tangram-figures, "
                          "figures: name -> {poses: 7 x [x, y, angle, flipped], category (optional)})")
    bad = [n for n, v in figures.items() if "category" in v and not (isinstance(v["category"], str) and v["category"])]
    if bad:
        raise ConfigError(f"{path}: figure {bad[0]!r} has a category that is not a non-empty string")
    return figures


def _library() -> dict[str, Any]:
    return read_library(library_file())


def figure_names() -> list[str]:
    """Names of all figures in the library, in file order."""
    return list(_library())


def figure_category(name: str) -> str:
    """The category figure ``name`` shows: its entry's ``category``, or (the shipped library, one
    figure per category) its own name. Several figures may show one category."""
    return _entry(name).get("category", name)


def figure_categories() -> list[str]:
    """The library's categories, in the order of their first figure: what the judge and the Tangram
    reward models name (the shipped library: the figure names)."""
    return list(dict.fromkeys(v.get("category", n) for n, v in _library().items()))


def category_figures(category: str) -> list[str]:
    """The figures (names, in file order) that show ``category``; one ConfigError line if none does."""
    names = [n for n, v in _library().items() if v.get("category", n) == category]
    if not names:
        raise ConfigError(f"category must be one of {figure_categories()}, got {category!r}")
    return names


def _entry(name: str) -> dict[str, Any]:
    lib = _library()
    if name not in lib:
        raise ConfigError(f"figure must be one of {list(lib)}, got {name!r}")
    return lib[name]


def figure_poses(name: str) -> np.ndarray:
    """The seven poses ``[7, 4]`` of figure ``name``."""
    return np.array(_entry(name)["poses"], dtype=np.float64)


def figure_state(name: str, core=None) -> np.ndarray:
    """Figure ``name`` as a Tangram state ``[30]``.

    The agent part ``(current, t)`` is ``(0, 0)``, or, given a ``TangramCore``, that core's first
    movable piece and 0, so the state can be fed to that core directly (e.g. as a reset state).
    """
    state = np.zeros(30)
    state[:28] = figure_poses(name).reshape(-1)
    if core is not None:
        state[28] = core.movable[0]
    return state


def augment_figure(state: np.ndarray, rng: np.random.Generator, max_shift: float, max_rotation: float) -> np.ndarray:
    """A whole-figure augmentation of a Tangram state ``[30]``: every pivot is rotated by one small
    angle drawn from ``[-max_rotation, max_rotation]`` (units of pi, about the figure's mean pivot)
    and shifted by one offset drawn from ``[-max_shift, max_shift]^2``; every piece's angle turns
    with it, so the figure stays rigid (and overlap-free)."""
    out = np.array(state, dtype=np.float64)
    pieces = out[:28].reshape(7, 4)
    theta = rng.uniform(-max_rotation, max_rotation)
    c, s = math.cos(math.pi * theta), math.sin(math.pi * theta)
    centre = pieces[:, :2].mean(axis=0)
    rel = pieces[:, :2] - centre
    pieces[:, :2] = centre + rel @ np.array([[c, s], [-s, c]]) + rng.uniform(-max_shift, max_shift, size=2)
    pieces[:, 2] += theta
    out[:28] = pieces.reshape(-1)
    return out


# --- training augmentations (ClipRendersDataModule(labelled="figures"), builtin:tangram) -----------
def piece_area_fractions() -> np.ndarray:
    """``[7]`` each piece's share of the figure's area (large triangles 1/4, medium triangle, square
    and parallelogram 1/8, small triangles 1/16; the shares sum to 1)."""
    areas = geo.polygon_areas(geo.BASE_SHAPES)  # the padded 4th triangle vertex is collinear: same area
    return areas / areas.sum()


def mirror_figure(state: np.ndarray) -> np.ndarray:
    """The figure reflected about the vertical line through its mean pivot: ``x -> 2 c - x`` for the
    pivots, and each piece mirrored in place (flip bit toggled, angle negated), which is exact for the
    pose convention of :func:`flatplay.envs.geometry.transform` (flip, rotate, translate)."""
    out = np.array(state, dtype=np.float64)
    pieces = out[:28].reshape(7, 4)
    centre = pieces[:, 0].mean()
    pieces[:, 0] = 2.0 * centre - pieces[:, 0]
    pieces[:, 2] = (-pieces[:, 2]) % 2.0
    pieces[:, 3] = 1.0 - pieces[:, 3]
    out[:28] = pieces.reshape(-1)
    return out


def rotate_figure(state: np.ndarray, theta: float) -> np.ndarray:
    """The figure turned rigidly by ``theta`` (units of pi, counter-clockwise) about its mean pivot."""
    out = np.array(state, dtype=np.float64)
    pieces = out[:28].reshape(7, 4)
    c, s = math.cos(math.pi * theta), math.sin(math.pi * theta)
    centre = pieces[:, :2].mean(axis=0)
    pieces[:, :2] = centre + (pieces[:, :2] - centre) @ np.array([[c, s], [-s, c]])
    pieces[:, 2] = (pieces[:, 2] + theta) % 2.0
    out[:28] = pieces.reshape(-1)
    return out


def figure_bounds(state: np.ndarray, pieces: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(low [2], high [2])``: the bounding box of the true corners of ``pieces`` (default all)."""
    verts = geo.piece_vertices(np.asarray(state, dtype=np.float64)[:28].reshape(7, 4))
    keep = geo.REAL_VERTEX.copy()
    if pieces is not None:
        keep &= np.isin(np.arange(7), pieces)[:, None]
    corners = verts[keep]
    return corners.min(axis=0), corners.max(axis=0)


def place_figure(state: np.ndarray, rng: np.random.Generator, max_rotation: float, mirror: bool = False,
                 margin: float = 0.0) -> np.ndarray:
    """A random rigid placement of a figure anywhere in the unit canvas: mirrored with probability 1/2
    (when ``mirror``), turned by an angle drawn from ``[-max_rotation, max_rotation]`` (units of pi),
    then shifted by a uniform offset over every position that keeps all its corners at least
    ``margin`` inside the canvas (a figure larger than the canvas is centred)."""
    out = np.array(state, dtype=np.float64)
    if mirror and rng.random() < 0.5:
        out = mirror_figure(out)
    out = rotate_figure(out, rng.uniform(-max_rotation, max_rotation) if max_rotation > 0 else 0.0)
    low, high = figure_bounds(out)
    lo, hi = margin - low, 1.0 - margin - high  # allowed shifts per axis
    shift = np.where(lo <= hi, rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi)), (lo + hi) / 2)
    out[:28].reshape(7, 4)[:, :2] += shift
    return out


def jitter_pieces(state: np.ndarray, rng: np.random.Generator, max_shift: float, max_rotation: float) -> np.ndarray:
    """Every piece moved on its own by a small offset from ``[-max_shift, max_shift]^2`` (canvas units)
    and turned by an angle from ``[-max_rotation, max_rotation]`` (units of pi): a hand-made, slightly
    imprecise copy of the figure (pieces may then touch or overlap a little)."""
    out = np.array(state, dtype=np.float64)
    pieces = out[:28].reshape(7, 4)
    pieces[:, :2] += rng.uniform(-max_shift, max_shift, size=(7, 2))
    pieces[:, 2] = (pieces[:, 2] + rng.uniform(-max_rotation, max_rotation, size=7)) % 2.0
    out[:28] = pieces.reshape(-1)
    return out


def displace_pieces(state: np.ndarray, rng: np.random.Generator, pieces, box=None, max_tries: int = 100) -> np.ndarray:
    """The figure with each piece of ``pieces`` moved to a random pivot in ``box`` (``(x_min, y_min,
    x_max, y_max)``, default the unit canvas) and a random angle, rejection-sampled (``max_tries`` per
    piece) so that it lies inside the canvas and overlaps no other piece; after ``max_tries`` the last
    candidate inside the canvas is kept even if it overlaps (the piece stays put if none was)."""
    out = np.array(state, dtype=np.float64)
    poses = out[:28].reshape(7, 4)
    x0, y0, x1, y1 = (0.0, 0.0, 1.0, 1.0) if box is None else (float(v) for v in box)
    for p in np.atleast_1d(np.asarray(pieces, dtype=np.int64)):
        others = np.delete(np.arange(7), p)
        fallback = None
        for _ in range(max_tries):
            cand = poses[p].copy()
            cand[:2] = rng.uniform((x0, y0), (x1, y1))
            cand[2] = rng.uniform(0.0, 2.0)
            verts = geo.transform(geo.BASE_SHAPES[p], cand)
            if not geo.inside_box(verts, (0.0, 0.0, 1.0, 1.0)).all():
                continue
            fallback = cand
            if not geo.overlaps(verts[None], geo.transform(geo.BASE_SHAPES[others], poses[others])).any():
                break
        if fallback is not None:
            poses[p] = fallback
    out[:28] = poses.reshape(-1)
    return out


def move_group(state: np.ndarray, rng: np.random.Generator, pieces, max_tries: int = 100) -> np.ndarray:
    """The figure with the pieces ``pieces`` moved together, rigidly: turned by a random angle about
    their mean pivot and shifted to a random place where all their corners lie in the canvas,
    rejection-sampled (``max_tries``) to overlap none of the other pieces (the last candidate is kept
    otherwise). A figure split this way keeps its parts but loses its arrangement."""
    out = np.array(state, dtype=np.float64)
    group = np.atleast_1d(np.asarray(pieces, dtype=np.int64))
    others = np.setdiff1d(np.arange(7), group)
    base = out[:28].reshape(7, 4).copy()
    for _ in range(max_tries):
        cand = np.array(base)
        theta = rng.uniform(0.0, 2.0)
        c, s = math.cos(math.pi * theta), math.sin(math.pi * theta)
        centre = cand[group, :2].mean(axis=0)
        cand[group, :2] = centre + (cand[group, :2] - centre) @ np.array([[c, s], [-s, c]])
        cand[group, 2] = (cand[group, 2] + theta) % 2.0
        low, high = figure_bounds(np.concatenate([cand.reshape(-1), [0.0, 0.0]]), group)
        lo, hi = -low, 1.0 - high
        if (lo > hi).any():
            continue
        cand[group, :2] += rng.uniform(lo, hi)
        out[:28] = cand.reshape(-1)
        verts = geo.piece_vertices(cand)
        if not len(others) or not geo.overlaps(verts[group][:, None], verts[others][None]).any():
            break
    return out


def legal(states: np.ndarray) -> np.ndarray:
    """``bool [N]``: every corner inside the unit canvas and no two pieces overlapping (touching is
    allowed), as the env requires of every state it reaches."""
    verts = geo.piece_vertices(np.asarray(states, dtype=np.float64)[:, :28].reshape(-1, 7, 4))
    inside = geo.inside_box(verts, (0.0, 0.0, 1.0, 1.0)).reshape(len(verts), -1).all(1)
    i, j = np.triu_indices(7, 1)
    return inside & ~geo.overlaps(verts[:, i], verts[:, j]).any(1)


def nudge_pieces(state: np.ndarray, rng: np.random.Generator, pieces, shift: np.ndarray, turn: np.ndarray,
                 max_tries: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The figure with each piece of ``pieces`` moved off its slot by about ``shift[k]`` canvas units
    in a random direction and turned by up to ``turn[k]`` (units of pi): a figure on its way to
    being assembled, or one a hand placed imprecisely. Every nudge keeps the state valid (inside the
    canvas, overlapping no other piece): a nudge that is not is halved, up to ``max_tries`` times,
    and otherwise dropped (the piece stays in its slot).

    Returns ``(state, errors [7])``: each piece's mean corner distance from its slot (canvas units;
    0 for the pieces left in place), the measure of how far the figure is from assembled that
    ``ClipRendersDataModule``'s graded targets are made of.
    """
    out = np.array(state, dtype=np.float64)
    poses = out[:28].reshape(7, 4)
    slots = geo.piece_vertices(poses.copy())
    errors = np.zeros(7)
    for k, p in enumerate(np.atleast_1d(np.asarray(pieces, dtype=np.int64))):
        others = np.delete(np.arange(7), p)
        angle = rng.uniform(0.0, 2.0 * math.pi)
        step = np.array([math.cos(angle), math.sin(angle)]) * float(shift[k])
        rot = rng.uniform(-1.0, 1.0) * float(turn[k])
        for _ in range(max_tries):
            cand = poses[p].copy()
            cand[:2] += step
            cand[2] = (cand[2] + rot) % 2.0
            verts = geo.transform(geo.BASE_SHAPES[p], cand)
            if geo.inside_box(verts, (0.0, 0.0, 1.0, 1.0)).all() and not geo.overlaps(
                    verts[None], geo.transform(geo.BASE_SHAPES[others], poses[others])).any():
                poses[p] = cand
                real = geo.REAL_VERTEX[p]
                errors[p] = float(np.linalg.norm(verts[real] - slots[p][real], axis=-1).mean())
                break
            step, rot = step / 2.0, rot / 2.0
    out[:28] = poses.reshape(-1)
    return out, errors


def nudged_figures(states: np.ndarray, rng: np.random.Generator, n: int, min_shift: float, max_shift: float,
                   max_turn: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` figures on their way to being assembled: ``(pick [n], states [n, D], errors [n, 7])``.
    Each is ``states[pick[i]]`` with ``k`` of 1..7 random pieces nudged (:func:`nudge_pieces`) by
    distances drawn log-uniformly from ``[min_shift, max_shift]`` canvas units and turned by up to
    ``max_turn`` (units of pi) times the distance over ``max_shift``."""
    pick = rng.integers(0, len(states), n)
    out, errors = np.array(states[pick], dtype=np.float64), np.zeros((n, 7))
    lo, hi = math.log(min_shift), math.log(max_shift)
    for i in range(n):
        k = int(rng.integers(1, 8))
        pieces = rng.choice(7, size=k, replace=False)
        shift = np.exp(rng.uniform(lo, hi, size=k))
        turn = max_turn * rng.uniform(0.0, 1.0, size=k) * shift / max_shift
        out[i], errors[i] = nudge_pieces(out[i], rng, pieces, shift, turn)
    return pick, out, errors


def assembly_weight(errors: np.ndarray, sigma: float) -> np.ndarray:
    """How assembled a figure is (errors ``[..., 7]`` -> ``[...]``), in [0, 1]: the area share of its pieces, each counted with
    ``exp(-(e / sigma)^2)`` for its corner error ``e`` (:func:`nudge_pieces`): 1 for the figure,
    falling smoothly as pieces leave their slots, 0 when none is near."""
    return (piece_area_fractions() * np.exp(-(np.asarray(errors) / sigma) ** 2)).sum(-1)


# --- how much an arrangement is like a figure, from poses (issue 20's graded targets) --------------
#: Corner relabellings ``[r, 4]`` under which each piece's padded corners map onto the same point set
#: by a rotation (triangles: none but the identity; square: quarter turns; parallelogram: half turn).
_SYMMETRIES = [np.array([[0, 1, 2, 3]])] * 5 + [np.array([[(i + r) % 4 for i in range(4)] for r in range(4)]),
                                                np.array([[0, 1, 2, 3], [2, 3, 0, 1]])]
#: The slots each piece may fill: its own, and its twin's for the two large and the two small triangles.
_SLOTS = [(0, 1), (0, 1), (2,), (3, 4), (3, 4), (5,), (6,)]


def _anchors() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ways one piece can say where a whole figure lies: ``(piece j [A], slot k [A], corner
    relabelling [A, 4])`` (a piece in its own slot or its twin's, under each of its symmetries)."""
    rows = [(j, k, perm) for j in range(7) for k in _SLOTS[j] for perm in _SYMMETRIES[j]]
    return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), np.stack([r[2] for r in rows]))


def _candidates() -> tuple[np.ndarray, np.ndarray]:
    """Per piece, the slots and relabellings it may fill: ``(slot [7, M], relabelling [7, M, 4])``,
    padded to ``M`` by repeating the first."""
    rows = [[(q, perm) for q in _SLOTS[p] for perm in _SYMMETRIES[p]] for p in range(7)]
    m = max(len(r) for r in rows)
    rows = [r + [r[0]] * (m - len(r)) for r in rows]
    return (np.array([[q for q, _ in r] for r in rows]), np.array([[perm for _, perm in r] for r in rows]))


_ANCHORS = _anchors()
_CANDIDATES = _candidates()


def figure_likeness(states: np.ndarray, sigma: float, names: list[str] | None = None,
                    chunk: int = 256) -> np.ndarray:
    """``[N, F]`` how far each state (``[N, D]`` Tangram states, all seven pieces) has come towards
    assembling each library figure (default all), in [0, 1], from the poses alone.

    For a figure, every piece of the state in turn is taken to be in its slot (the two large and the
    two small triangles may swap, symmetric pieces count every symmetric way): that fixes where and
    at what angle the figure would lie (a 2-D Procrustes fit of the slot's corners to the piece's).
    The other pieces are then counted by their area share, each with ``exp(-(e / sigma)^2)`` of its
    mean corner distance ``e`` from the nearer of its slots in that figure (each twin on its own, so
    the two may both be nearest one slot; :func:`assembly_weight`), and the
    anchor's own share is taken out: ``(W - a_j) / (1 - a_j)``. The likeness is the best over the
    anchors: 1 for the figure itself wherever it lies and however it is turned, falling smoothly
    as pieces leave their slots, about 0 for a random arrangement (no two pieces as in the figure).
    """
    states = np.asarray(states, dtype=np.float64)
    names = figure_names() if names is None else list(names)
    area = piece_area_fractions()
    corners = geo.piece_vertices(states[:, :28].reshape(-1, 7, 4))  # [N, 7, 4, 2]
    j, k, perm = _ANCHORS
    cand_slot, cand_perm = _CANDIDATES
    out = np.zeros((len(states), len(names)))
    for f, name in enumerate(names):
        slots = geo.piece_vertices(figure_poses(name))  # [7, 4, 2]
        src = slots[k[:, None], perm]  # [A, 4, 2]: each anchor's slot corners in the piece's corner order
        sc = src.mean(1)  # [A, 2]
        a = src - sc[:, None]
        rel = slots[None] - sc[:, None, None]  # [A, 7, 4, 2] the figure about each anchor's slot centre
        for start in range(0, len(states), chunk):
            c = corners[start:start + chunk]  # [n, 7, 4, 2]
            dst = c[:, j]  # [n, A, 4, 2]
            dc = dst.mean(2)  # [n, A, 2]
            b = dst - dc[:, :, None]
            theta = np.arctan2((a[None, ..., 0] * b[..., 1] - a[None, ..., 1] * b[..., 0]).sum(-1),
                               (a[None, ..., 0] * b[..., 0] + a[None, ..., 1] * b[..., 1]).sum(-1))  # [n, A]
            cos, sin = np.cos(theta)[..., None, None], np.sin(theta)[..., None, None]
            moved = np.stack([cos * rel[None, ..., 0] - sin * rel[None, ..., 1],
                              sin * rel[None, ..., 0] + cos * rel[None, ..., 1]], -1) + dc[:, :, None, None]
            # [n, A, 7, M, 4, 2]: each piece against each slot it may fill, in each corner order
            options = moved[:, :, cand_slot[..., None], cand_perm]
            err = np.linalg.norm(c[:, None, :, None] - options, axis=-1).mean(-1).min(-1)  # [n, A, 7]
            w = assembly_weight(err, sigma)  # [n, A]
            out[start:start + chunk, f] = np.clip(((w - area[j]) / (1.0 - area[j])).max(1), 0.0, 1.0)
    return out


def category_likeness(states: np.ndarray, sigma: float, categories: list[str] | None = None) -> np.ndarray:
    """``[N, C]`` :func:`figure_likeness` of each category (default all): the best over its figures."""
    categories = figure_categories() if categories is None else list(categories)
    groups = [category_figures(c) for c in categories]
    like = figure_likeness(states, sigma, [n for g in groups for n in g])
    ends = np.cumsum([len(g) for g in groups])
    return np.stack([like[:, e - len(g):e].max(1) for g, e in zip(groups, ends)], 1)


# --- designing figures: exact covers on the tangram lattice -------------------------------------
# In units of the small triangle's leg (SCALE / sqrt(8)) every piece of the set has integer corners
# when its edges run along the axes or the diagonals: large triangles legs 2, medium triangle
# hypotenuse 2, small triangles legs 1, the square side 1, the parallelogram sides 1 and sqrt(2).
# A silhouette of area 8 whose corners are lattice points and whose edges run the same ways is then
# a union of quarter cells (each unit cell cut by both diagonals), and a figure is an exact cover of
# those quarters by the seven pieces.
LATTICE_UNIT = geo.SCALE / math.sqrt(8.0)
_LATTICE_SHAPES = (  # in the order of geo.PIECE_NAMES
    ((0, 0), (2, 0), (0, 2)), ((0, 0), (2, 0), (0, 2)), ((0, 0), (2, 0), (1, 1)),
    ((0, 0), (1, 0), (0, 1)), ((0, 0), (1, 0), (0, 1)), ((0, 0), (1, 0), (1, 1), (0, 1)),
    ((0, 0), (1, 0), (2, 1), (1, 1)))


def _lattice_orientations(shape) -> list[np.ndarray]:
    """The distinct placements of ``shape`` under the 8 symmetries of the square lattice, each moved
    so its lowest corner coordinates are 0."""
    seen, out = set(), []
    for flip in (1, -1):
        for turns in range(4):
            pts = np.array(shape, dtype=np.int64) * np.array([flip, 1])
            for _ in range(turns):
                pts = np.stack([-pts[:, 1], pts[:, 0]], axis=1)
            pts = pts - pts.min(axis=0)
            key = frozenset(map(tuple, pts.tolist()))
            if key not in seen:
                seen.add(key)
                out.append(pts)
    return out


def _inside(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``[n]`` whether each point lies inside ``polygon`` (even-odd rule; no point here lies on an edge)."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    for (x1, y1), (x2, y2) in zip(polygon, np.roll(polygon, -1, axis=0)):
        if y1 == y2:
            continue
        crosses = (y1 > y) != (y2 > y)
        inside ^= crosses & (x < (x2 - x1) * (y - y1) / (y2 - y1) + x1)
    return inside


def lattice_figure(polygon, centre=(0.5, 0.5)) -> np.ndarray:
    """The seven poses ``[7, 4]`` (the library's format) of a figure filling ``polygon`` exactly.

    ``polygon`` is the silhouette's corners ``[k, 2]`` in lattice units (the small triangle's leg,
    :data:`LATTICE_UNIT` canvas units), integers, edges along the axes or the diagonals, area 8 (the
    seven pieces' area). The cover is found by a depth-first exact-cover search over the polygon's
    quarter cells (the first cover in a fixed order: deterministic), then placed with the polygon's
    vertex mean at ``centre`` and snapped to exact poses (:func:`flatplay.envs.geometry.pose_from_vertices`);
    a cover with the parallelogram mirrored (which the default env, unable to flip, cannot build) is
    mirrored as a whole, so every pose has ``flipped`` 0 (the judge reads a figure and its mirror
    image alike).
    Raises ConfigError if the polygon is not on the lattice, has another area, or has no cover.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ConfigError(f"a silhouette is a list of at least 3 [x, y] corners, got {np.asarray(polygon).tolist()}")
    if not np.allclose(poly, np.round(poly)):
        raise ConfigError(f"silhouette corners must be integers (lattice units), got {poly.tolist()}")
    edges = np.roll(poly, -1, axis=0) - poly
    if not np.all((edges[:, 0] == 0) | (edges[:, 1] == 0) | (np.abs(edges[:, 0]) == np.abs(edges[:, 1]))):
        raise ConfigError("silhouette edges must run along the axes or the diagonals of the lattice")
    area = float(geo.polygon_areas(poly))
    if abs(area - 8.0) > 1e-9:
        raise ConfigError(f"a silhouette of the seven pieces has area 8 (lattice units), got {area:g}")
    low = poly.min(axis=0)
    poly = poly - low
    width, height = (int(v) for v in poly.max(axis=0))
    cells = np.stack(np.meshgrid(np.arange(width), np.arange(height), indexing="ij"), -1).reshape(-1, 1, 2) + 0.5
    quarters = (cells + np.array([[0, -1], [1, 0], [0, 1], [-1, 0]]) / 3.0).reshape(-1, 2)  # S, E, N, W
    target = _inside(poly, quarters)
    options_of: dict[tuple, list[tuple[frozenset, np.ndarray]]] = {}  # per shape (twins share theirs)
    for shape in _LATTICE_SHAPES:
        if shape in options_of:
            continue
        options = options_of[shape] = []  # (quarter set, corners)
        for pts in _lattice_orientations(shape):
            span = pts.max(axis=0)
            for dx in range(width - span[0] + 1):
                for dy in range(height - span[1] + 1):
                    corners = pts + (dx, dy)
                    covered = _inside(corners.astype(np.float64), quarters)
                    if not (covered & ~target).any():
                        options.append((frozenset(np.flatnonzero(covered).tolist()), corners))
    placements = [options_of[shape] for shape in _LATTICE_SHAPES]  # per piece
    by_quarter: dict[int, list[tuple[int, frozenset, np.ndarray]]] = {}
    for piece, options in enumerate(placements):
        for covered, corners in options:
            for q in covered:
                by_quarter.setdefault(q, []).append((piece, covered, corners))
    chosen: dict[int, np.ndarray] = {}

    def cover(free: frozenset) -> bool:
        if not free:
            return True
        q = min(free)
        for piece, covered, corners in by_quarter.get(q, ()):
            # twins fill their slots in order, so each cover is found once
            if piece in chosen or (piece in (1, 4) and piece - 1 not in chosen) or not covered <= free:
                continue
            chosen[piece] = corners
            if cover(free - covered):
                return True
            del chosen[piece]
        return False

    if not cover(frozenset(np.flatnonzero(target).tolist())):
        raise ConfigError(f"the seven pieces cannot fill the silhouette {np.asarray(polygon).tolist()} on the lattice")
    corners = {p: (c - poly.mean(axis=0)) * LATTICE_UNIT for p, c in chosen.items()}
    poses = np.stack([geo.pose_from_vertices(p, np.asarray(centre) + corners[p]) for p in range(7)])
    if poses[6, 3]:  # a mirrored parallelogram, which the default env cannot make: mirror the figure
        poses = np.stack([geo.pose_from_vertices(p, np.asarray(centre) + corners[p] * (-1.0, 1.0)) for p in range(7)])
    return poses
