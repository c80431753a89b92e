"""The ShapeGridWorld judge: a chamfer nearest-neighbour match of the on-cells against digit
templates (issue 12, Section 1; templates rebuilt in issue 21). No network, no training, no loss.

Templates (``templates="digits+mnist"``, the shipped judge): two handwriting styles, neither of them
data any shipped reward model trains on (builtin:digits and its unregularized twin train on MNIST's
*training* images since issue 21):

* 600 images per digit of the MNIST *test* set (t10k), drawn at random (both of t10k's writer
  populations) from the part of ``split_indices(10000, 0.2, 0)`` that the judge does not validate on,
  bundled in
  ``flatplay/judges/mnist_templates.npz`` (so the judge needs no MNIST folder;
  :func:`make_mnist_templates` rebuilds it from ../shared/data/mnist);
* the 1,438 images of the training split of scikit-learn's bundled digits
  (:func:`flatplay.data.splits.split_indices` ``(1797, 0.2, 0)``).

Each template image is resized to 32 x 32 and thresholded at half intensity: a stroke mask, never
registered to the grid, so the judge shares neither weights nor loss with a reward model, nor its
data path (no grid registration, no farthest-point thinning, no random arrangements). It is
validated on both held-out sets, registered to the grid: 1,000 MNIST test images of the other part
of that split (drawn at random too, bundled) and the 359 held-out scikit-learn digits. One style alone does not read
the other (measured, docs/recognizability.md): scikit-learn templates alone recognize about half of
the registered MNIST digits, MNIST templates alone under half of scikit-learn's. ``"digits:train"``
(the judge before issue 21), ``"mnist"`` and ``"glyphs"`` (digits from matplotlib's fonts) are
kept to measure those choices (``python -m flatplay.judges.calibrate --compare``). Built templates
are cached in the user's cache folder (:func:`digit_templates`): the first use on a machine takes
seconds, later processes read them in a fraction of a second.

Matching, in coordinates normalised for position and size (centroid at 0, RMS radius 1):

* ``d_AT``: mean distance from the creation's on-cells to the template's stroke (the template's
  distance transform, looked up bilinearly);
* ``d_TA``: mean distance from ``points`` farthest-point samples of the stroke to the nearest
  on-cell (the creation's distance transform at twice the resolution);
* ``d = (d_AT + d_TA) / 2`` (symmetric chamfer); a category's distance is the mean of its ``k``
  nearest templates; its score is ``max(0, 1 - d / scale)`` with ``scale`` = 0.3 RMS radii.

Calibration caps the random arrangements recognized at 1 % (:attr:`ChamferJudge.max_random`).
Grey values (``color``) are ignored: an object is on or not.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from flatplay.data.digits import DIGIT_CATEGORIES, load_bundled_digits
from flatplay.data.glyphs import render_glyphs
from flatplay.data.splits import split_indices
from flatplay.errors import ConfigError, FlatplayError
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


def registered_states(core: Any, images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Images (white on black) registered to ``core``'s grid (A.1.1) as states: each lit cell an
    object, the remaining objects on random free cells (``core.state_from_cells``)."""
    from flatplay.data.grid import register_images

    cells, values = register_images(images, core)
    states = []
    for c, v in zip(cells, values):
        present = c[:, 0] >= 0
        states.append(core.state_from_cells(c[present], rng=rng, values=v[present] if core.params.color else None))
    return np.stack(states).astype(np.float64)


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


TEMPLATE_SOURCES = ("digits+mnist", "digits:train", "mnist", "glyphs")
GLYPHS_PER_DIGIT = 150
MNIST_TEMPLATES = Path(__file__).parent / "mnist_templates.npz"
MNIST_PER_DIGIT = 600   # templates per digit from the MNIST test set
MNIST_VALIDATION = 1000  # held-out MNIST test images the judge is validated on


def make_mnist_templates(folder: str, path: Path = MNIST_TEMPLATES, per_digit: int = MNIST_PER_DIGIT,
                         n_validation: int = MNIST_VALIDATION, seed: int = 0) -> dict[str, np.ndarray]:
    """Write the judge's MNIST file from an MNIST folder (``../shared/data/mnist``): of the test set
    (t10k) split by ``split_indices(10000, 0.2, 0)``, ``per_digit`` images of each digit from the
    larger part (``templates``) and ``n_validation`` images of the smaller part (``validation``: held
    out from the templates), each drawn in a random order (``default_rng(seed)``), with their labels
    and t10k indices (stored sorted).

    Drawn at random, not the first ones by index: t10k's first 5,000 images were written by other
    people (NIST's SD-3, Census Bureau staff) than its last 5,000 (SD-1, students), and the first are
    the cleaner ones (LeCun et al.'s MNIST page). Taking the lowest indices, as this function did until
    21 December, drew every template and every validation image from the first half: a judge of one
    writer population, validated on that population only."""
    from flatplay.atomic import write_npz
    from flatplay.data.mnist import load_mnist

    images, labels = load_mnist(folder, "test")
    part, held = split_indices(len(images), 0.2, 0)
    rng = np.random.default_rng(seed)
    part, held = rng.permutation(part), rng.permutation(held)
    pick = np.sort(np.concatenate([part[labels[part] == c][:per_digit] for c in range(len(DIGIT_CATEGORIES))]))
    val = np.sort(held[:n_validation])
    arrays = {"template_images": images[pick], "template_labels": labels[pick].astype(np.uint8),
              "template_index": pick.astype(np.int32), "validation_images": images[val],
              "validation_labels": labels[val].astype(np.uint8), "validation_index": val.astype(np.int32)}
    write_npz(path, **arrays)
    return arrays


@functools.lru_cache(maxsize=1)
def mnist_judge_data() -> dict[str, np.ndarray]:
    """The bundled MNIST test images of the judge (:func:`make_mnist_templates`)."""
    with np.load(MNIST_TEMPLATES, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def template_images(source: str = "digits+mnist", val_fraction: float = 0.2,
                    split_seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """``(images [h, w] white on black, labels int [K])`` of a template source: ``"digits+mnist"``
    (the shipped judge: both of the next two), ``"digits:train"`` the training split of
    scikit-learn's digits, ``"mnist"`` the bundled MNIST test images (:func:`mnist_judge_data`),
    ``"glyphs"`` the digits 0-9 drawn from matplotlib's fonts (:func:`flatplay.data.glyphs.render_glyphs`,
    augmented, seed 0)."""
    if source == "digits+mnist":
        a, la = template_images("digits:train", val_fraction, split_seed)
        b, lb = template_images("mnist", val_fraction, split_seed)
        return a + b, np.concatenate([la, lb])
    if source == "digits:train":
        images, labels = load_bundled_digits()
        train, _ = split_indices(len(images), val_fraction, split_seed)
        return list(images[train]), np.asarray(labels[train], dtype=np.int64)
    if source == "mnist":
        data = mnist_judge_data()
        return list(data["template_images"]), data["template_labels"].astype(np.int64)
    if source == "glyphs":
        images, labels = render_glyphs(GLYPHS_PER_DIGIT, seed=0, categories=DIGIT_CATEGORIES)
        return list(images), np.asarray(labels, dtype=np.int64)
    _fail(f"templates must be one of {list(TEMPLATE_SOURCES)}, got {source!r}")


@functools.lru_cache(maxsize=4)
def digit_templates(source: str = "digits+mnist", val_fraction: float = 0.2, split_seed: int = 0,
                    points: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The templates of ``source`` (:func:`template_images`): ``(distance rasters float32 [g*g, K]``
    (point-major, see :func:`_bilinear`), ``stroke samples [K, points, 2], labels int [K])``, in
    normalised coordinates. Cached in memory, and on disk in :func:`cache_folder`, one file per
    :func:`templates_key` (about 230 MB for the shipped source; the :data:`CACHE_FILES` used last
    are kept): :func:`build_templates` takes seconds, reading the file a fraction of a second. A file
    that is missing, damaged or not of this key is built and written again, silently."""
    images, labels = template_images(source, val_fraction, split_seed)
    key = templates_key(images, labels, source, val_fraction, split_seed, points)
    path = templates_cache_path(source, key)
    cached = _read_templates(path, key, len(images), points)
    if cached is None:
        cached = build_templates(images, points)
        _write_templates(path, key, *cached)
    else:
        try:
            os.utime(path)  # used now: the last to be pruned
        except OSError:
            pass
    return cached[0], cached[1], np.asarray(labels)


def build_templates(images: list[np.ndarray], points: int) -> tuple[np.ndarray, np.ndarray]:
    """``(distance rasters float32 [g*g, K], stroke samples [K, points, 2])`` of template images
    (white on black), computed (:func:`digit_templates` without its caches). The rasters are built
    256 templates at a time and each block is transposed into place (no second copy of the whole
    array: that transpose was most of a second).

    Deterministic: OpenCV's precise distance transform (AVX2 and AVX-512 code) rounds about 2 % of
    the distances one float32 ulp differently depending on where its output lies in memory (its
    address modulo 32 bytes), so the rasters used to differ in those ulps from process to process
    with the allocator's state; every output here starts on a 64-byte boundary."""
    g = int(round(2 * EXTENT / CELL))
    rasters = np.empty((g * g, len(images)), dtype=np.float32)
    block = _aligned((256, g, g))  # g * g * 4 bytes a raster: a multiple of 64, so every block[k] is aligned
    norms = []
    for start in range(0, len(images), len(block)):
        part = images[start:start + len(block)]
        for k, raw in enumerate(part):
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
            cv2.distanceTransform(1 - on, cv2.DIST_L2, cv2.DIST_MASK_PRECISE, dst=block[k])
            block[k] *= np.float32(CELL)
            norms.append(norm)
        rasters[:, start:start + len(part)] = block[:len(part)].reshape(len(part), -1).T
    return rasters, stroke_samples(norms, points)


def _aligned(shape: tuple[int, ...], align: int = 64) -> np.ndarray:
    """An uninitialised float32 array of ``shape`` whose data starts on an ``align``-byte boundary."""
    n = math.prod(shape) * 4
    raw = np.empty(n + align, dtype=np.uint8)
    start = -raw.ctypes.data % align
    return raw[start:start + n].view(np.float32).reshape(shape)


CACHE_FORMAT = 1  # part of every cache key: raise it when the cached file's layout changes
CACHE_FILES = 4   # template files kept in the cache folder: the ones used last


def cache_folder() -> Path:
    """flatplay's folder of the user's cache: ``$XDG_CACHE_HOME/flatplay`` (an absolute
    ``XDG_CACHE_HOME``), else ``~/.cache/flatplay``."""
    root = os.environ.get("XDG_CACHE_HOME", "")
    return (Path(root) if os.path.isabs(root) else Path.home() / ".cache") / "flatplay"


def templates_cache_path(source: str, key: str) -> Path:
    """The cache file of :func:`digit_templates` for a :func:`templates_key` (named by the source, for
    people, and the key)."""
    return cache_folder() / f"chamfer-templates_{re.sub(r'[^A-Za-z0-9+-]', '-', source)}_{key[:16]}.npz"


def templates_key(images: list[np.ndarray], labels: np.ndarray, source: str, val_fraction: float,
                  split_seed: int, points: int) -> str:
    """SHA-256 (hex) of everything :func:`build_templates` depends on: the template images and
    labels, the options, this module's source (its constants and the build) and
    :func:`flatplay.registration.farthest_points`' source, the NumPy and OpenCV versions and the CPU
    features OpenCV dispatches to."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": CACHE_FORMAT, "source": source, "val_fraction": val_fraction,
                         "split_seed": split_seed, "points": points, "numpy": np.__version__,
                         "cv2": cv2.__version__, "cpu": cv2.getCPUFeaturesLine()}, sort_keys=True).encode())
    h.update(Path(__file__).read_bytes())
    h.update(inspect.getsource(farthest_points).encode())
    h.update(np.ascontiguousarray(labels, dtype=np.int64))
    for image in images:
        h.update(f"{image.shape}{image.dtype.str}".encode())
        h.update(np.ascontiguousarray(image))
    return h.hexdigest()


def _read_templates(path: Path, key: str, n: int, points: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(rasters, samples)`` of the cache file written under ``key`` for ``n`` templates, else None:
    no file, a damaged one (:func:`flatplay.npz.load_npz`; the archive's CRC-32 is checked as it is
    read), another key, or arrays of other shapes."""
    from flatplay.npz import load_npz

    g = int(round(2 * EXTENT / CELL))
    try:
        data = load_npz(path, ("key", "rasters", "samples"))
    except FlatplayError:
        return None
    rasters, samples = data["rasters"], data["samples"]
    if (set(data) != {"key", "rasters", "samples"} or data["key"].shape != () or str(data["key"]) != key
            or rasters.dtype != np.float32 or rasters.shape != (g * g, n) or not rasters.flags.c_contiguous
            or samples.dtype != np.float64 or samples.shape != (n, points, 2)):
        return None
    return rasters, samples


def _write_templates(path: Path, key: str, rasters: np.ndarray, samples: np.ndarray) -> None:
    """Store :func:`digit_templates`' cache file atomically (:func:`flatplay.atomic.atomic_path`),
    first removing what interrupted writes left in the folder, then all but the :data:`CACHE_FILES`
    template files used last; skipped when the folder is busy (another process writes it),
    unwritable or full: the templates are in memory anyway."""
    from flatplay.atomic import atomic_path, folder_lock, remove_temps

    try:
        with folder_lock(path.parent):
            remove_temps(path.parent)
            with atomic_path(path) as tmp, open(tmp, "wb") as f:
                np.savez(f, key=np.array(key), rasters=rasters, samples=samples)
            others = [p for p in path.parent.glob("chamfer-templates_*.npz") if p != path]
            for old in sorted(others, key=lambda p: p.stat().st_mtime_ns, reverse=True)[CACHE_FILES - 1:]:
                old.unlink()
    except (OSError, FlatplayError):
        pass


def stroke_samples(norms: list[np.ndarray], points: int) -> np.ndarray:
    """``[K, points, 2]``: per stroke ``[m_k, 2]`` the ``points`` farthest-point samples of
    :func:`flatplay.registration.farthest_points` (start at index 0), computed for 256 strokes of
    similar length at once: the same picks from the same arithmetic, in a fraction of the time of one
    call per template (it was most of the judge's first-use cost); a stroke with fewer pixels repeats
    its picks cyclically."""
    out = np.empty((len(norms), points, 2))
    long = [k for k, n in enumerate(norms) if len(n) >= points]
    for k in set(range(len(norms))) - set(long):
        pick = farthest_points(norms[k], points)
        out[k] = norms[k][np.resize(pick, points)]
    long.sort(key=lambda k: len(norms[k]))  # strokes of similar length together: little padding
    for start in range(0, len(long), 256):
        chunk = long[start:start + 256]
        out[chunk] = _farthest_batch([norms[k] for k in chunk], points)
    return out


def _farthest_batch(norms: list[np.ndarray], points: int) -> np.ndarray:
    """:func:`stroke_samples` of strokes with at least ``points`` pixels each."""
    long = list(range(len(norms)))
    m = max(len(norms[k]) for k in long)
    pts = np.zeros((len(long), m, 2))
    valid = np.zeros((len(long), m), dtype=bool)
    for row, k in enumerate(long):
        pts[row, :len(norms[k])] = norms[k]
        valid[row, :len(norms[k])] = True
    rows = np.arange(len(long))
    xs, ys = pts[..., 0].copy(), pts[..., 1].copy()

    def dist_to(i: np.ndarray) -> np.ndarray:  # the norm of farthest_points: sqrt(dx * dx + dy * dy)
        dx, dy = xs - xs[rows, i][:, None], ys - ys[rows, i][:, None]
        d = np.sqrt(dx * dx + dy * dy)
        d[~valid] = -np.inf
        return d

    chosen = [np.zeros(len(long), dtype=np.int64)]
    dist = dist_to(chosen[0])
    for _ in range(points - 1):
        chosen.append(dist.argmax(1))
        dist = np.minimum(dist, dist_to(chosen[-1]))
    return pts[rows[:, None], np.stack(chosen, 1)]


class ChamferJudge(Judge):
    """Which digit a ShapeGridWorld creation's on-cells match best (see the module docstring);
    ``categories`` "0".."9", ``scores`` ``max(0, 1 - d / 0.3)`` of the chamfer distance d.

    Options: ``templates`` (:func:`template_images`; all but "digits+mnist" only to measure the
    alternatives), ``k`` (templates averaged per category), ``points`` (stroke samples per
    template), ``val_fraction`` / ``split_seed`` (the split of scikit-learn's digits whose training
    part are templates and whose held-out part validates), ``chunk`` (states per batch).
    """

    kind = "chamfer"
    max_random = 0.01  # calibration: at most 1 % of random arrangements recognized (issue 21)

    def __init__(self, core: Any, threshold: float = math.nan, *, templates: str = "digits+mnist", k: int = 3,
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
        """Every held-out registered digit of the sets :meth:`validation_sets` names, pooled."""
        sets = list(self.validation_sets(core, rng).values())
        return np.concatenate([s for s, _ in sets]), [name for _, names in sets for name in names]

    def validation_sets(self, core: Any, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, list[str]]]:
        """Held-out registered digits the templates leave out: ``"digits"``, scikit-learn's held-out
        split (every one), and, for templates with MNIST, ``"mnist"``, the bundled held-out MNIST
        test images; each registered to ``core``'s grid (A.1.1) as the env's true creations are."""
        out = {"digits": core.true_creations(rng, 10 ** 6, "heldout", val_fraction=self.val_fraction,
                                             split_seed=self.split_seed)}
        if self.templates in ("digits+mnist", "mnist"):
            out["mnist"] = registered_states(core, mnist_judge_data()["validation_images"], rng), [
                str(int(v)) for v in mnist_judge_data()["validation_labels"]]
        return out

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
