"""The Tangram judge: silhouette match against the figure library (issue 12, Section 1).

A creation is judged by its outline alone: the union of the drawn pieces as a binary mask, never
their colours or which piece lies where, so a figure built with other pieces in the same outline
counts. Its score for figure f is the intersection over union (IoU) of its mask with f's mask
under the best rigid alignment: translation, rotation in steps of ``angle_step`` degrees (default
5, never coarser than 15) and mirror.

How (batched, no per-pair drawing):

1. Every figure is drawn once per rotation and mirror into a small window centred on its area
   centroid, at ``px_per_unit`` pixels per canvas unit (masks ``[V, W*W]``, V = figures x angles x 2).
2. A state's drawn pieces are rasterised the same way, centred on *their* area centroid (so the
   translation is fixed up to the centroid shift a missing or extra piece causes); its full area
   counts in the union even where it leaves the window.
3. One matrix product gives the intersections with all V variants; for each figure the best
   ``refine`` variants are then searched over integer pixel shifts of up to ``max_shift`` px.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any, Sequence

import cv2
import numpy as np

from flatplay.envs import geometry as geo
from flatplay.errors import ConfigError
from flatplay.figures import figure_category, figure_names, figure_poses
from flatplay.judges.base import Judge

FRACTION_BITS = 4  # sub-pixel vertex precision of the rasteriser (1/16 px)


def _fail(message: str) -> None:
    raise ConfigError(f"silhouette judge: {message}")


def _rasterize(polys: np.ndarray, size: int, mask: np.ndarray | None = None) -> np.ndarray:
    """uint8 ``[size, size]`` mask of convex polygons ``[k, m, 2]`` given in pixel coordinates."""
    out = np.zeros((size, size), dtype=np.uint8) if mask is None else mask
    fixed = np.rint(np.asarray(polys) * (1 << FRACTION_BITS)).astype(np.int32)
    for poly in fixed:
        cv2.fillConvexPoly(out, poly, 1, lineType=cv2.LINE_8, shift=FRACTION_BITS)
    return out


def area_centroid(vertices: np.ndarray, shown: np.ndarray) -> np.ndarray:
    """Area centroids ``[N, 2]`` of the union of the shown pieces (``vertices [N, 7, 4, 2]``,
    ``shown`` bool ``[N, 7]``; the pieces do not overlap). States showing nothing get (0, 0)."""
    areas = geo.polygon_areas(vertices) * shown
    total = areas.sum(-1, keepdims=True)
    cents = (geo.centroids(vertices) * areas[..., None]).sum(-2)
    return np.where(total > 0, cents / np.where(total > 0, total, 1.0), 0.0)


def mirror_state(state: np.ndarray, axis_x: float = 0.5) -> np.ndarray:
    """A Tangram state ``[30]`` mirrored about the vertical line ``x = axis_x``: every piece's pivot
    is reflected, its angle negated and its flip toggled (a mirrored piece is the flipped piece
    turned the other way: ``M R(a) F^f = R(-a) F^(1-f)`` with ``M = F = diag(-1, 1)``)."""
    out = np.array(state, dtype=np.float64)
    poses = out[:28].reshape(7, 4)
    poses[:, 0] = 2 * axis_x - poses[:, 0]
    poses[:, 2] = (-poses[:, 2]) % 2.0
    poses[:, 3] = 1.0 - poses[:, 3]
    return out


def rigid_state(state: np.ndarray, angle: float, shift: Sequence[float] = (0.0, 0.0),
                mirror: bool = False) -> np.ndarray:
    """A Tangram state ``[30]`` moved as one rigid body: mirrored (about its mean pivot's vertical
    line) if asked, rotated by ``angle`` (units of pi, counter-clockwise, about the mean pivot) and
    shifted by ``shift``. What a figure built elsewhere, turned or mirrored, looks like."""
    out = np.array(state, dtype=np.float64)
    poses = out[:28].reshape(7, 4)
    centre = poses[:, :2].mean(0)
    if mirror:
        out = mirror_state(out, float(centre[0]))
        poses = out[:28].reshape(7, 4)
    c, s = math.cos(math.pi * angle), math.sin(math.pi * angle)
    rel = poses[:, :2] - centre
    poses[:, :2] = centre + rel @ np.array([[c, s], [-s, c]]) + np.asarray(shift, dtype=np.float64)
    poses[:, 2] = (poses[:, 2] + angle) % 2.0
    return out


def random_placement(core: Any, state: np.ndarray, rng: np.random.Generator, max_shift: float = 0.2,
                     tries: int = 100) -> np.ndarray:
    """``state`` as one rigid body at a random angle, mirrored with probability 1/2 and shifted by
    up to ``max_shift`` canvas units, redrawn until every piece lies in the canvas (the last try
    without the shift, which keeps a centred figure inside)."""
    for attempt in range(tries):
        shift = rng.uniform(-max_shift, max_shift, 2) if attempt < tries - 1 else np.zeros(2)
        out = rigid_state(state, float(rng.uniform(0.0, 2.0)), shift, bool(rng.integers(2)))
        if bool(geo.inside_box(core.vertices(out), (0.0, 0.0, 1.0, 1.0)).all()):
            return out
    return out


def move_piece(state: np.ndarray, piece: int, rng: np.random.Generator, tries: int = 1000) -> np.ndarray:
    """A Tangram ``state [30]`` with ``piece`` moved to a random place in the canvas that overlaps no
    other piece and is at least two piece radii from where it was (unchanged if none is found)."""
    poses = np.array(state[:28], dtype=np.float64).reshape(7, 4)
    others = geo.transform(np.delete(geo.BASE_SHAPES, piece, 0), np.delete(poses, piece, 0))
    reach = 2 * float(np.linalg.norm(geo.BASE_SHAPES[piece], axis=-1).max())
    for _ in range(tries):
        cand = poses[piece].copy()
        cand[:2] = rng.uniform(0.0, 1.0, 2)
        verts = geo.transform(geo.BASE_SHAPES[piece], cand)
        if np.linalg.norm(cand[:2] - poses[piece, :2]) > reach and geo.inside_box(verts, (0.0, 0.0, 1.0, 1.0)).all() \
                and not geo.overlaps(verts[None], others).any():
            out = np.array(state, dtype=np.float64)
            out[piece * 4:piece * 4 + 2] = cand[:2]
            return out
    return np.array(state, dtype=np.float64)


def library_digest(names: Sequence[str]) -> str:
    """A short digest of the figures' poses: a calibration stays valid only for the same library."""
    data = json.dumps({n: np.round(figure_poses(n), 9).tolist() for n in names}, sort_keys=True)
    return hashlib.sha1(data.encode()).hexdigest()[:12]


class SilhouetteJudge(Judge):
    """IoU of a Tangram creation's silhouette with each library figure under the best rigid
    alignment (see the module docstring). ``categories`` are the figures' categories
    (:func:`flatplay.figures.figure_category`; the shipped library: the figure names); a category's
    score is the best IoU of its figures (:meth:`figure_scores` gives them one by one).

    Options: ``figures`` (names, default the whole library), ``px_per_unit`` (mask resolution,
    pixels per canvas unit; the seven pieces together are 0.25 x 0.25 units), ``angle_step``
    (degrees, at most 15, dividing 360), ``max_shift`` (px of the translation search around the
    centroid alignment) and ``refine`` (variants per figure that get the translation search).
    """

    kind = "silhouette"

    def __init__(self, core: Any, threshold: float = math.nan, *, figures: Sequence[str] | None = None,
                 px_per_unit: int = 96, angle_step: float = 5.0, max_shift: int = 2, refine: int = 3,
                 chunk: int = 64):
        super().__init__(core, threshold, figures=None if figures is None else list(figures),
                         px_per_unit=px_per_unit, angle_step=angle_step, max_shift=max_shift, refine=refine,
                         chunk=chunk)
        names = list(figure_names() if figures is None else figures)
        if not names:
            _fail("figures must name at least one figure of the library")
        known = figure_names()
        unknown = [n for n in names if n not in known]
        if unknown:
            _fail(f"figures must be library figures {known}, got {unknown[0]!r}")
        if isinstance(px_per_unit, bool) or not isinstance(px_per_unit, (int, np.integer)) or px_per_unit < 16:
            _fail(f"px_per_unit must be an integer >= 16, got {px_per_unit!r}")
        if not isinstance(angle_step, (int, float)) or not 0 < angle_step <= 15 \
                or abs(360 / angle_step - round(360 / angle_step)) > 1e-9:
            _fail(f"angle_step must be at most 15 degrees and divide 360, got {angle_step!r}")
        for name, value, low in (("max_shift", max_shift, 0), ("refine", refine, 1), ("chunk", chunk, 1)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                _fail(f"{name} must be an integer >= {low}, got {value!r}")
        self.figures = names
        self.categories = list(dict.fromkeys(figure_category(n) for n in names))
        self._figure_category = np.array([self.categories.index(figure_category(n)) for n in names])
        self.px_per_unit, self.angle_step = int(px_per_unit), float(angle_step)
        self.max_shift, self.refine, self.chunk = int(max_shift), int(refine), int(chunk)
        self._build([geo.piece_vertices(figure_poses(n)) for n in names])

    def settings(self) -> dict[str, Any]:
        active = [int(i) for i in np.flatnonzero(self.core.active)]
        env = {} if len(active) == geo.N_PIECES else {"pieces": active}
        return {"figures": list(self.figures), "library": library_digest(self.figures),
                "px_per_unit": self.px_per_unit, "angle_step": self.angle_step,
                "max_shift": self.max_shift, "refine": self.refine, "env_params": env}

    def calibration_creations(self, core: Any, rng: np.random.Generator,
                              per_figure: int = 20) -> tuple[np.ndarray, list[str]]:
        """Every figure ``per_figure`` times, each turned by a uniform angle, mirrored with
        probability 1/2 and shifted (redrawn until it lies in the canvas): the judge claims to be
        blind to all three, so it is calibrated on them. Labels: the figures' categories."""
        states, labels = [], []
        for name in self.figures:
            base = core.creation_state(name)
            for _ in range(per_figure):
                states.append(random_placement(core, base, rng))
                labels.append(figure_category(name))
        return np.stack(states), labels

    def damaged_creations(self, core: Any, states: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """"moved <piece>": the creations with that piece moved to a random free place, for the
        smallest and the largest piece (1/16 and 1/4 of the area)."""
        return {f"moved {geo.PIECE_NAMES[p]}": np.stack([move_piece(s, p, rng) for s in states]) for p in (3, 0)}

    # --- the figure masks --------------------------------------------------------------------------
    def _build(self, figure_vertices: list[np.ndarray]) -> None:
        rel = []
        for verts in figure_vertices:
            centre = area_centroid(verts[None], np.ones((1, geo.N_PIECES), dtype=bool))[0]
            rel.append(verts - centre)
        radius = max(float(np.linalg.norm(r, axis=-1).max()) for r in rel)
        self.half = int(math.ceil(radius * self.px_per_unit)) + 2
        self.size = 2 * self.half
        angles = np.arange(0.0, 360.0 - 1e-9, self.angle_step)
        masks, meta = [], []
        for f, r in enumerate(rel):
            for mirror in (0, 1):
                base = r * np.array([-1.0 if mirror else 1.0, 1.0])
                for a in angles:
                    c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
                    turned = base @ np.array([[c, s], [-s, c]])
                    masks.append(_rasterize(self._to_pixels(turned, self.half), self.size).reshape(-1))
                    meta.append((f, a, mirror))
        self.masks = np.stack(masks).astype(np.float32)        # [V, W*W]
        self.mask_area = self.masks.sum(1)                      # [V]
        self.variant_figure = np.array([m[0] for m in meta])   # [V]
        self.variant_angle = np.array([m[1] for m in meta])
        self.variant_mirror = np.array([m[2] for m in meta])
        self.n_angles = len(angles)

    def _to_pixels(self, rel: np.ndarray, centre_px: float) -> np.ndarray:
        """Canvas offsets from the centroid (y up) -> pixel coordinates in a window whose centroid
        pixel is ``centre_px`` (y down)."""
        return np.stack([centre_px + rel[..., 0] * self.px_per_unit,
                         centre_px - rel[..., 1] * self.px_per_unit], -1)

    # --- scoring -----------------------------------------------------------------------------------
    def _state_windows(self, vertices: np.ndarray, shown: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per state: ``crops [n, W+2s, W+2s]`` (the mask around its centroid, margin s = max_shift)
        and ``areas [n]`` (its whole mask's pixel count)."""
        ms, half = self.max_shift, self.half
        wc = self.size + 2 * ms
        centres = area_centroid(vertices, shown)
        crops = np.zeros((len(vertices), wc, wc), dtype=np.float32)
        areas = np.zeros(len(vertices), dtype=np.float64)
        for i, (verts, show, centre) in enumerate(zip(vertices, shown, centres)):
            if not show.any():
                continue
            rel = verts[show] - centre
            reach = int(math.ceil(np.abs(rel).max() * self.px_per_unit)) + 2
            big_half = max(reach, half + ms)
            mask = _rasterize(self._to_pixels(rel, big_half), 2 * big_half)
            areas[i] = float(mask.sum())
            lo = big_half - half - ms
            crops[i] = mask[lo:lo + wc, lo:lo + wc]
        return crops, areas

    def scores(self, states: np.ndarray) -> np.ndarray:
        """``[N, C]`` each category's score: the best :meth:`figure_scores` of its figures."""
        per_figure = self.figure_scores(states)
        if len(self.figures) == len(self.categories):  # one figure per category, in the same order
            return per_figure
        out = np.zeros((len(per_figure), len(self.categories)))
        for c in range(len(self.categories)):
            out[:, c] = per_figure[:, self._figure_category == c].max(1)
        return out

    def figure_scores(self, states: np.ndarray) -> np.ndarray:
        """IoU ``[N, F]`` of each state's silhouette with each figure under the best alignment."""
        states = np.asarray(states, dtype=np.float64)
        vertices = self.core.vertices(states).reshape(-1, geo.N_PIECES, 4, 2)
        shown = self.core.drawn(states).reshape(-1, geo.N_PIECES)
        out = np.zeros((len(vertices), len(self.figures)))
        for start in range(0, len(vertices), self.chunk):
            sl = slice(start, start + self.chunk)
            out[sl] = self._score_chunk(vertices[sl], shown[sl])
        return out

    def _score_chunk(self, vertices: np.ndarray, shown: np.ndarray) -> np.ndarray:
        ms, w = self.max_shift, self.size
        n, n_fig = len(vertices), len(self.figures)
        crops, areas = self._state_windows(vertices, shown)
        centred = crops[:, ms:ms + w, ms:ms + w].reshape(n, -1)
        inter = centred @ self.masks.T                                     # [n, V]
        iou = inter / np.maximum(areas[:, None] + self.mask_area[None] - inter, 1.0)
        per_fig = iou.reshape(n, n_fig, -1)                                # variants grouped by figure
        k = min(self.refine, per_fig.shape[-1])
        top = np.argsort(-per_fig, axis=-1)[..., :k]                        # [n, F, k]
        ids = (top + np.arange(n_fig)[None, :, None] * per_fig.shape[-1]).reshape(n, -1)
        if ms == 0:
            best = np.take_along_axis(iou, ids, 1)
        else:
            shifts = [(dy, dx) for dy in range(2 * ms + 1) for dx in range(2 * ms + 1)]
            views = np.stack([crops[:, dy:dy + w, dx:dx + w] for dy, dx in shifts], 1).reshape(n, len(shifts), -1)
            chosen = self.masks[ids]                                       # [n, F*k, W*W]
            inter_s = np.matmul(views, chosen.transpose(0, 2, 1))          # [n, S, F*k]
            union = areas[:, None, None] + self.mask_area[ids][:, None, :] - inter_s
            best = (inter_s / np.maximum(union, 1.0)).max(1)               # [n, F*k]
        scores = best.reshape(n, n_fig, k).max(-1)
        scores[areas == 0] = 0.0
        return np.clip(scores, 0.0, 1.0)
