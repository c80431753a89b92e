"""The ShapeGridWorld judge: a chamfer nearest-neighbour match of the on-cells against digit
templates (issue 12, Section 1). No network, no training, no loss.

Templates. Each template is one scikit-learn digit *image* of the training split
(:func:`flatplay.data.splits.split_indices`, the split the reward models train on), upsampled to
32 x 32 and thresholded at half intensity: a stroke mask, never registered to the grid. So the
judge shares neither weights nor loss with a reward model, and not its data path either (no grid
registration, no farthest-point thinning, no random arrangements); the held-out split it is
validated on is the one training and ``flatplay compare`` hold out. Why not a source that shares
nothing at all, such as digits drawn from matplotlib's fonts (:mod:`flatplay.data.glyphs`,
``templates="glyphs"``)? Measured with the same matcher on the 359 held-out registered digits of the
default grid (``python -m flatplay.judges.calibrate --glyphs``), font templates reach an accuracy of
0.376 (handwritten 2s read as the fonts' 1, 6s as 4, 4s as 0, 9s as 5) against 0.919 for these:
such a judge would not say what a person reads (docs/recognizability.md).

Matching, in coordinates normalised for position and size (centroid at 0, RMS radius 1):

* ``d_AT``: mean distance from the creation's on-cells to the template's stroke (the template's
  distance transform, looked up bilinearly);
* ``d_TA``: mean distance from ``points`` farthest-point samples of the stroke to the nearest
  on-cell (the creation's distance transform at twice the resolution);
* ``d = (d_AT + d_TA) / 2`` (symmetric chamfer); a category's distance is the mean of its ``k``
  nearest templates; its score is ``max(0, 1 - d / scale)`` with ``scale`` = 0.3 RMS radii.

Grey values (``color``) are ignored: an object is on or not.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import cv2
import numpy as np

from flatplay.data.digits import DIGIT_CATEGORIES, load_bundled_digits
from flatplay.data.glyphs import render_glyphs
from flatplay.data.splits import split_indices
from flatplay.errors import ConfigError
from flatplay.judges.base import Judge
from flatplay.registration import farthest_points

EXTENT = 2.75      # the distance rasters cover [-EXTENT, EXTENT]^2 in normalised units
CELL = 1.0 / 16    # their cell size; the creation's own raster has cells of CELL / 2
TEMPLATE_PX = 32   # template images (scikit-learn's 8 x 8 digits) are resized to this size
SCALE = 0.3        # a chamfer distance of SCALE RMS radii or more scores 0


def _fail(message: str) -> None:
    raise ConfigError(f"chamfer judge: {message}")


def normalise(points: np.ndarray) -> np.ndarray:
    """Points ``[..., m, 2]`` moved to centroid 0 and scaled to RMS radius 1 (a single point
    stays at 0)."""
    points = np.asarray(points, dtype=np.float64)
    rel = points - points.mean(-2, keepdims=True)
    radius = np.sqrt((rel ** 2).sum(-1).mean(-1))[..., None, None]
    return rel / np.maximum(radius, 1e-9)


def _bilinear(rasters: np.ndarray, g: int, points: np.ndarray, cell: float) -> np.ndarray:
    """Rasters stored point-major, ``[g*g, B]`` (row ``y * g + x``; cell centres at
    ``-EXTENT + (i + 1/2) cell``), sampled at normalised points ``[m, 2]`` -> ``[m, B]``. Beyond the
    raster the distance outside is added, so a distance transform stays a distance. (Point-major:
    each lookup reads one contiguous row, which is what makes thousands of templates fast.)"""
    u = np.clip((points + EXTENT) / cell - 0.5, 0.0, g - 1.0 - 1e-6)
    i0 = np.floor(u).astype(np.int64)
    f = (u - i0).astype(np.float32)
    row = i0[:, 1] * g + i0[:, 0]
    fx, fy = f[:, :1], f[:, 1:]
    top = rasters[row] * (1 - fx) + rasters[row + 1] * fx
    bottom = rasters[row + g] * (1 - fx) + rasters[row + g + 1] * fx
    inside = np.clip(points, -EXTENT + cell / 2, EXTENT - cell / 2)
    return top * (1 - fy) + bottom * fy + np.linalg.norm(points - inside, axis=-1).astype(np.float32)[:, None]


def _distance_raster(points: np.ndarray, cell: float) -> np.ndarray:
    """float32 ``[g, g]``: distance (normalised units) to the nearest of ``points [m, 2]``."""
    g = int(round(2 * EXTENT / cell))
    marks = np.ones((g, g), dtype=np.uint8)
    idx = np.clip(np.rint((points + EXTENT) / cell - 0.5).astype(np.int64), 0, g - 1)
    marks[idx[:, 1], idx[:, 0]] = 0
    return cv2.distanceTransform(marks, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * np.float32(cell)


def with_strays(core: Any, states: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """ShapeGridWorld ``states [N, D]`` with ``k`` objects of each moved to random free cells."""
    p = core.params
    cells = core.cells(states).copy()
    for c in cells:
        free = np.setdiff1d(np.arange(p.width * p.height), c[:, 1] * p.width + c[:, 0])
        movers = rng.choice(len(c), size=min(k, len(c), len(free)), replace=False)
        targets = rng.choice(free, size=len(movers), replace=False)
        c[movers] = np.stack([targets % p.width, targets // p.width], -1)
    return core.state_from_cells(cells)


TEMPLATE_SOURCES = ("digits:train", "glyphs")
GLYPHS_PER_DIGIT = 150


def template_images(source: str = "digits:train", val_fraction: float = 0.2,
                    split_seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(images [K, h, w] white on black, labels int [K])`` of a template source:
    ``"digits:train"`` (the shipped judge) is the training split of scikit-learn's digits;
    ``"glyphs"`` the digits 0-9 drawn from matplotlib's fonts (:func:`flatplay.data.glyphs.render_glyphs`,
    augmented, seed 0), which share nothing with any reward model: kept to measure that choice."""
    if source == "digits:train":
        images, labels = load_bundled_digits()
        train, _ = split_indices(len(images), val_fraction, split_seed)
        return images[train], labels[train]
    if source == "glyphs":
        return render_glyphs(GLYPHS_PER_DIGIT, seed=0, categories=DIGIT_CATEGORIES)
    _fail(f"templates must be one of {list(TEMPLATE_SOURCES)}, got {source!r}")


@functools.lru_cache(maxsize=4)
def digit_templates(source: str = "digits:train", val_fraction: float = 0.2, split_seed: int = 0,
                    points: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The templates of ``source`` (:func:`template_images`): ``(distance rasters float32 [g*g, K]``
    (point-major, see :func:`_bilinear`), ``stroke samples [K, points, 2], labels int [K])``, in
    normalised coordinates. Cached (seconds to build; about 45 MB for the shipped source)."""
    images, labels = template_images(source, val_fraction, split_seed)
    g = int(round(2 * EXTENT / CELL))
    rasters = np.empty((len(images), g, g), dtype=np.float32)
    samples = np.empty((len(images), points, 2))
    for k, raw in enumerate(images):
        image = raw.astype(np.float32) / max(float(raw.max()), 1.0)
        stroke = cv2.resize(image, (TEMPLATE_PX, TEMPLATE_PX), interpolation=cv2.INTER_LINEAR) > 0.5
        rows, cols = np.nonzero(stroke)
        px = np.stack([cols, rows], -1).astype(np.float64)
        centre = px.mean(0)
        radius = max(float(np.sqrt(((px - centre) ** 2).sum(-1).mean())), 1e-9)
        # the stroke mask warped into the raster (image px -> normalised -> raster cell), plus every
        # stroke pixel's centre so that thin strokes survive the warp
        s = 1.0 / (radius * CELL)
        warp = np.array([[s, 0.0, (EXTENT - centre[0] / radius) / CELL - 0.5],
                         [0.0, s, (EXTENT - centre[1] / radius) / CELL - 0.5]])
        on = cv2.warpAffine(stroke.astype(np.uint8), warp, (g, g), flags=cv2.INTER_NEAREST)
        norm = (px - centre) / radius
        idx = np.clip(np.rint((norm + EXTENT) / CELL - 0.5).astype(np.int64), 0, g - 1)
        on[idx[:, 1], idx[:, 0]] = 1
        rasters[k] = cv2.distanceTransform(1 - on, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * np.float32(CELL)
        pick = farthest_points(norm, points)
        samples[k] = norm[pick] if len(pick) == points else norm[np.resize(pick, points)]
    return np.ascontiguousarray(rasters.reshape(len(images), -1).T), samples, np.asarray(labels)


class ChamferJudge(Judge):
    """Which digit a ShapeGridWorld creation's on-cells match best (see the module docstring);
    ``categories`` "0".."9", ``scores`` ``max(0, 1 - d / 0.3)`` of the chamfer distance d.

    Options: ``templates`` (:func:`template_images`; "glyphs" only to measure the alternative),
    ``k`` (templates averaged per category), ``points`` (stroke samples per template),
    ``val_fraction`` / ``split_seed`` (the training split whose images are the templates: the
    reward models' own split, so the held-out digits stay unseen), ``chunk`` (states per batch).
    """

    kind = "chamfer"

    def __init__(self, core: Any, threshold: float = math.nan, *, templates: str = "digits:train", k: int = 3,
                 points: int = 32, val_fraction: float = 0.2, split_seed: int = 0, chunk: int = 64):
        super().__init__(core, threshold, templates=templates, k=k, points=points, val_fraction=val_fraction,
                         split_seed=split_seed, chunk=chunk)
        if templates not in TEMPLATE_SOURCES:
            _fail(f"templates must be one of {list(TEMPLATE_SOURCES)}, got {templates!r}")
        for name, value, low in (("k", k, 1), ("points", points, 4), ("chunk", chunk, 1)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                _fail(f"{name} must be an integer >= {low}, got {value!r}")
        if not isinstance(val_fraction, (int, float)) or not 0.0 < val_fraction < 1.0:
            _fail(f"val_fraction must lie in (0, 1), got {val_fraction!r}")
        self.k, self.points, self.chunk = int(k), int(points), int(chunk)
        self.val_fraction, self.split_seed = float(val_fraction), int(split_seed)
        self.templates = templates
        self.rasters, self.samples, self.labels = digit_templates(templates, self.val_fraction, self.split_seed,
                                                                  self.points)
        self.categories = list(DIGIT_CATEGORIES)
        self._members = [np.flatnonzero(self.labels == c) for c in range(len(self.categories))]
        if min(len(m) for m in self._members) < self.k:
            _fail(f"k must be at most the number of templates of every digit, got {self.k}")

    def settings(self) -> dict[str, Any]:
        p = self.core.params
        return {"templates": self.templates, "val_fraction": self.val_fraction, "split_seed": self.split_seed,
                "k": self.k, "points": self.points,
                "env_params": {"width": int(p.width), "height": int(p.height), "n_pixels": int(p.n_pixels)}}

    def calibration_creations(self, core: Any, rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
        """Every held-out registered digit of the split the templates leave out."""
        return core.true_creations(rng, 10 ** 6, "heldout", val_fraction=self.val_fraction,
                                   split_seed=self.split_seed)

    def damaged_creations(self, core: Any, states: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """"k strays": the creations with k of their objects moved to random free cells (k = 1, 2, 4)."""
        return {f"{k} strays": with_strays(core, states, k, rng) for k in (1, 2, 4)}

    def distances(self, states: np.ndarray) -> np.ndarray:
        """Chamfer distances ``[N, K]`` of states ``[N, D]`` to every template."""
        cells = self.core.cells(np.asarray(states, dtype=np.float64)).astype(np.float64)   # [N, n, 2]
        flat_samples = self.samples.reshape(-1, 2)
        n_tmpl = len(self.samples)
        g = int(round(2 * EXTENT / CELL))
        out = np.empty((len(cells), n_tmpl), dtype=np.float32)
        for start in range(0, len(cells), self.chunk):
            pts = normalise(cells[start:start + self.chunk])                               # [c, n, 2]
            c, m = pts.shape[:2]
            to_stroke = _bilinear(self.rasters, g, pts.reshape(-1, 2), CELL).reshape(c, m, n_tmpl).mean(1)
            own = np.stack([_distance_raster(p, CELL / 2).reshape(-1) for p in pts], -1)     # [g'*g', c]
            to_cells = _bilinear(own, 2 * g, flat_samples, CELL / 2).reshape(n_tmpl, self.points, c).mean(1)
            out[start:start + c] = 0.5 * (to_stroke + to_cells.T)
        return out

    def category_distances(self, states: np.ndarray) -> np.ndarray:
        """``[N, 10]``: per digit, the mean chamfer distance of its ``k`` nearest templates."""
        d = self.distances(states)
        out = np.empty((len(d), len(self.categories)))
        for c, members in enumerate(self._members):
            out[:, c] = np.partition(d[:, members], self.k - 1, axis=1)[:, :self.k].mean(1)
        return out

    def scores(self, states: np.ndarray) -> np.ndarray:
        return np.clip(1.0 - self.category_distances(states) / SCALE, 0.0, 1.0)

    def best(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest digit by distance (scores that clip to 0 would tie)."""
        d = self.category_distances(states)
        best = d.argmin(1)
        return best, np.clip(1.0 - d[np.arange(len(d)), best] / SCALE, 0.0, 1.0)
