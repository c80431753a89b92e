"""Image registration: an image <-> a ShapeGridWorld arrangement (Appendix A.1.1, Table A.3).

:func:`register` reads an image (a path or an array), resizes it to the render size
(``width * size`` x ``height * size`` px), averages its channels, optionally thins the strokes to
their skeleton, and correlates every grid cell with a disk kernel (the disk inscribed in the cell,
the pixel block a ShapeGridWorld object covers). Cells whose correlation exceeds
``threshold_ratio * max`` become objects, with grey value ``correlation / max``. With
``max_objects`` the cells are thinned to that many by farthest-point sampling, which keeps points
spread evenly along the strokes so that the shape stays readable. :func:`to_image` is the inverse:
it draws cells exactly as the environment renders them.

Ordinary pictures (a photo or scan of a digit, any size, either polarity) need two more steps to
look like what a model trained on registered digits saw: ``invert="auto"`` reads the polarity from
the image (:func:`dark_on_light`), and ``fit=True`` frames the strokes like the training digits
(:func:`fit_strokes`: contrast stretched from the background to the ink, the strokes' bounding box
cropped and scaled, aspect kept, to fill the grid; scikit-learn's digits span the full height of
their frame). Without the framing a digit that fills half its picture lands as a small narrow shape
in the middle of the grid, which the builtin model reads as a "1". :func:`register_to_grid` does
all of it with a model's own grid (what ``flatplay score`` does before scoring).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import cv2
import numpy as np

from flatplay.envs import core_class
from flatplay.errors import ConfigError
from flatplay.images import read_image


@dataclasses.dataclass(frozen=True)
class Registration:
    """A registered image: ``cells`` int [n, 2] (x = column, y = row), ``values`` float [n] in (0, 1]."""

    cells: np.ndarray
    values: np.ndarray
    width: int = 28
    height: int = 28
    inverted: bool = False  # the image was read as dark strokes on light and inverted

    def __len__(self) -> int:
        return len(self.cells)

    def params(self, **overrides: Any):
        """:class:`ShapeGridParams` whose initial arrangement is this registration (n_pixels = n)."""
        fields = dict(width=self.width, height=self.height, n_pixels=len(self.cells),
                      initial_cells=tuple(map(tuple, self.cells.tolist())),
                      initial_values=tuple(self.values.tolist()))
        fields.update(overrides)
        return grid_core().params_cls(**fields)


def register(image: Any, *, width: int = 28, height: int = 28, threshold_ratio: float = 0.0,
             skeletonize: bool = False, invert: bool | str = False, max_objects: int | None = None,
             grey: bool = False, size: int = 8, fit: bool | float = False) -> Registration:
    """Register ``image`` (path or array; uint8/float; grey, RGB or RGBA; any size) to a grid (A.1.1).

    The expected image is white strokes on black unless ``invert`` (Table A.3); ``invert="auto"``
    decides from the image (:func:`dark_on_light`). ``fit`` frames the strokes like the training
    digits before registering (:func:`fit_strokes`; a number in (0, 1] is the share of the frame
    the strokes fill, e.g. :data:`MNIST_FILL`); without it the whole image is resized to
    the grid. ``grey=False`` reads
    the image as binary (Table A.3's mode "1": grey level > 0.5 after resizing) and gives objects of
    value 1; ``grey=True`` keeps grey levels and values ``correlation / max``. ``threshold_ratio``
    (Table A.3, default 0: every cell the strokes touch) keeps cells whose disk correlation exceeds
    that fraction of the maximum. ``max_objects`` caps the number of objects (farthest-
    point sampling from the strongest cell). ``size`` is the render size of one cell in px.
    Returns cells in raster order (row by row).
    """
    width = positive_int("width", width)
    height = positive_int("height", height)
    size = positive_int("size", size)
    if not isinstance(threshold_ratio, (int, float)) or not 0.0 <= threshold_ratio < 1.0:
        raise ConfigError(f"registration: threshold_ratio must lie in [0, 1), got {threshold_ratio!r}")
    if max_objects is not None:
        max_objects = positive_int("max_objects", max_objects)
    if not (isinstance(invert, bool) or invert == "auto"):
        raise ConfigError(f"registration: invert must be True, False or 'auto', got {invert!r}")

    grey_image = _read_grey(image)
    inverted = dark_on_light(grey_image) if invert == "auto" else bool(invert)
    if inverted:
        grey_image = 1.0 - grey_image
    if fit is not False and not (isinstance(fit, (int, float)) and 0.0 < float(fit) <= 1.0):
        raise ConfigError(f"registration: fit must be True, False or a share of the frame in (0, 1], got {fit!r}")
    if fit:
        canvas = fit_strokes(grey_image, width * size, height * size, 1.0 if fit is True else float(fit))
    else:
        canvas = cv2.resize(grey_image, (width * size, height * size),
                            interpolation=cv2.INTER_AREA if grey_image.shape[0] > height * size else cv2.INTER_LINEAR)
    if not grey or skeletonize:  # Table A.3 mode "1": a binary image
        canvas = (canvas > 0.5).astype(np.float64)
    if skeletonize:
        from skimage.morphology import skeletonize as _skeleton  # 0.35 s to import: only when asked for

        canvas = _skeleton(canvas > 0).astype(np.float64)
    score = _disk_correlation(canvas, width, height, size)

    peak = score.max()
    if peak <= 0:
        return Registration(np.zeros((0, 2), dtype=np.int64), np.zeros(0), width, height, inverted)
    rows, cols = np.nonzero(score > threshold_ratio * peak)
    cells = np.stack([cols, rows], axis=-1).astype(np.int64)
    values = score[rows, cols] / peak
    if max_objects is not None and len(cells) > max_objects:
        keep = np.sort(farthest_points(cells, max_objects, start=int(np.argmax(values))))
        cells, values = cells[keep], values[keep]
    if not grey:
        values = np.ones(len(cells))
    return Registration(cells, values, width, height, inverted)


def to_image(cells: Any, params: Any = None, *, values: np.ndarray | None = None) -> np.ndarray:
    """The inverse of :func:`register`: uint8 [h, w, 3] of ``cells [n, 2]`` (or a Registration)
    drawn by :meth:`ShapeGridCore.render_cells` with ``params`` (a ShapeGridParams or a dict;
    default: the registration's grid with the other defaults). A Registration's grey values are
    drawn when ``params.color`` is on."""
    if isinstance(cells, Registration):
        if params is None:
            params = {"width": cells.width, "height": cells.height}
        values = cells.values if values is None else values
        cells = cells.cells
    if params is None:
        params = grid_core().params_cls()
    elif isinstance(params, dict):
        params = grid_core().params_cls(**{"n_pixels": 1, **params})
    core = grid_core()(params)
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:  # nothing registered: the empty canvas
        return np.full(core.image_shape, 255 if params.invert else 0, dtype=np.uint8)
    if values is not None and params.color:
        return core.render_cells(cells[None], np.asarray(values, dtype=np.float64)[None])[0]
    return core.render_cells(cells[None])[0]


def dark_on_light(grey: np.ndarray) -> bool:
    """Whether ``grey [h, w]`` (floats in [0, 1]) shows dark strokes on a light background.

    The background is the median of the image's outer ring (2% of the shorter side, at least one
    pixel); strokes pull the image's mean away from it, down for dark strokes and up for light
    ones, whatever the background's own level (paper, a grey photo, black). A uniform image
    counts as light on dark (nothing to invert)."""
    grey = np.asarray(grey, dtype=np.float64)
    return bool(grey.mean() < _background(grey))


MNIST_FILL = 20 / 28  # MNIST's framing: each digit scaled into a 20 x 20 box of its 28 x 28 frame


def fit_strokes(grey: np.ndarray, out_width: int, out_height: int, fill: float = 1.0) -> np.ndarray:
    """Frame light strokes ``grey [h, w]`` (in [0, 1], on a darker background) like the training digits:
    float ``[out_height, out_width]`` in [0, 1].

    Levels are stretched so that the background (the median of the outer ring) becomes 0 and the
    ink (the brightest 3 x 3 mean, so one hot pixel does not count) 1; the bounding box of the
    stroke pixels (> 0.5 after stretching, the level registration binarises at) is cropped and
    scaled, aspect kept, until it touches the output's border (scikit-learn's digits fill the height
    of their 8 x 8 frame: 1792 of 1797 span all 8 rows), centred; ``fill < 1`` scales it into that
    share of the output instead (MNIST: :data:`MNIST_FILL`). An image without strokes gives zeros."""
    if fill != 1.0:
        inner_w, inner_h = max(1, round(out_width * fill)), max(1, round(out_height * fill))
        out = np.zeros((out_height, out_width))
        top, left = (out_height - inner_h) // 2, (out_width - inner_w) // 2
        out[top:top + inner_h, left:left + inner_w] = fit_strokes(grey, inner_w, inner_h)
        return out
    grey = np.asarray(grey, dtype=np.float64)
    out = np.zeros((out_height, out_width))
    background = _background(grey)
    ink = float(cv2.blur(grey, (3, 3)).max()) if min(grey.shape) >= 3 else float(grey.max())
    if ink - background <= 1e-6:
        return out
    stretched = np.clip((grey - background) / (ink - background), 0.0, 1.0)
    strokes = stretched > 0.5
    if not strokes.any():
        return out
    rows, cols = np.flatnonzero(strokes.any(axis=1)), np.flatnonzero(strokes.any(axis=0))
    crop = stretched[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    scale = min(out_width / crop.shape[1], out_height / crop.shape[0])
    w = min(out_width, max(1, round(crop.shape[1] * scale)))
    h = min(out_height, max(1, round(crop.shape[0] * scale)))
    resized = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    top, left = (out_height - h) // 2, (out_width - w) // 2
    out[top:top + h, left:left + w] = np.clip(resized, 0.0, 1.0)
    return out


def _background(grey: np.ndarray) -> float:
    """The median of the outer ring of ``grey [h, w]`` (2% of the shorter side, at least 1 px)."""
    k = max(1, round(0.02 * min(grey.shape)))
    ring = np.concatenate([grey[:k].ravel(), grey[-k:].ravel(), grey[:, :k].ravel(), grey[:, -k:].ravel()])
    return float(np.median(ring))


@dataclasses.dataclass(frozen=True)
class GridImage:
    """An image as a grid env draws it: ``image`` uint8 [h, w, 3] (what a model scores) and the
    ``registration`` it was drawn from (None: the image already was a render of that grid)."""

    image: np.ndarray
    registration: Registration | None


GRID_ENV = "shapegrid"  # the env whose renders images are registered to


def grid_core() -> type:
    """The core class of :data:`GRID_ENV`, from the env table (registration builds on the table, not
    on the env's module, which itself builds on registered data: flatplay.data.grid)."""
    return core_class(GRID_ENV)


def register_to_grid(image: Any, params: Any, *, invert: bool | str = "auto", fit: bool | float = True) -> GridImage:
    """``image`` (path or array) registered to the grid of ``params`` (a ShapeGridParams or its dict,
    e.g. a scorer's metadata ``render.params``) and drawn by that env: the grid's width, height and
    cell size, at most ``n_pixels`` objects, grey values with ``color``, shape and inversion of the
    env's renders; polarity detected (``invert="auto"``) and strokes framed like the training digits
    (``fit``) unless told otherwise.

    An image that already is a render of this grid (:func:`is_render`: e.g. a run's ``final.png``
    or ``flatplay register``'s output) is returned unchanged."""
    params = grid_params(params)
    data = read_image(image, "rgb", what="registration") if isinstance(image, (str, os.PathLike)) else image
    array = np.asarray(data)
    if is_render(array, params):
        return GridImage(array.astype(np.uint8), None)
    reg = register(array, width=params.width, height=params.height, size=params.size, invert=invert, fit=fit,
                   max_objects=params.n_pixels, grey=params.color)
    return GridImage(to_image(reg, params), reg)


def is_render(image: Any, params: Any) -> bool:
    """Whether ``image`` is exactly what the grid of ``params`` draws for some cells: the render's
    shape, every cell either background or the cell sprite in one grey level, nothing outside the
    sprites."""
    params = grid_params(params)
    image = np.asarray(image)
    s, h, w = params.size, params.height, params.width
    if image.shape != (h * s, w * s, 3) or image.dtype != np.uint8:
        return False
    bg = 255 if params.invert else 0
    sprite = to_image(np.zeros((1, 2), dtype=np.int64), params)[:s, :s, 0] != bg
    blocks = image.reshape(h, s, w, s, 3).transpose(0, 2, 1, 3, 4)  # [h, w, s, s, 3]
    inside, outside = blocks[:, :, sprite], blocks[:, :, ~sprite]   # [h, w, k, 3]
    return bool((outside == bg).all() and (inside == inside[:, :, :1, :1]).all())


def grid_params(params: Any):
    """``params`` as the grid env's params dataclass (ShapeGridParams): given as one or as its dict."""
    params_cls = grid_core().params_cls
    if isinstance(params, params_cls):
        return params
    if isinstance(params, dict):
        try:
            return params_cls(**params)
        except TypeError as e:  # a key this version's ShapeGridWorld does not know
            raise ConfigError(f"registration: grid params do not fit ShapeGridWorld ({e})") from None
    raise ConfigError(f"registration: grid params must be ShapeGridParams or a dict, got {type(params).__name__}")


def farthest_points(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices of ``k`` of ``points [m, d]`` chosen greedily, each the farthest from those already
    chosen (starting at index ``start``): an even spread along the strokes."""
    points = np.asarray(points, dtype=np.float64)
    chosen = [start]
    dist = np.linalg.norm(points - points[start], axis=1)
    for _ in range(min(k, len(points)) - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def _disk_correlation(canvas: np.ndarray, width: int, height: int, size: int) -> np.ndarray:
    """float [height, width]: the image correlated with the cell's inscribed disk, one value per cell."""
    c = (np.arange(size) + 0.5) - size / 2.0
    disk = (c[:, None] ** 2 + c[None, :] ** 2 <= (size / 2.0) ** 2).astype(np.float64)
    blocks = canvas.reshape(height, size, width, size)
    return np.einsum("iajb,ab->ij", blocks, disk)


def _read_grey(image: Any) -> np.ndarray:
    """float64 [h, w] in [0, 1] from a path or an array (channels averaged, alpha dropped).

    Files are read by :func:`flatplay.images.read_image` (RGB; alpha composited on white, 16-bit
    scaled by 65535). Arrays: uint8 and uint16 images are divided by their type's maximum; other
    images (bool, int, float) with values above 1 (e.g. scikit-learn's digits, 0..16) by their maximum.
    """
    if isinstance(image, (str, os.PathLike)):
        data = read_image(image, "rgb", what="registration")
    else:
        data = np.asarray(image)
    if data.ndim == 3 and data.shape[-1] in (1, 3, 4):
        data = data[..., :3].mean(axis=-1) if data.shape[-1] > 1 else data[..., 0]
    elif data.ndim != 2:
        raise ConfigError(f"registration: image must be [h, w] or [h, w, 1|3|4], got shape {data.shape}")
    if data.size == 0 or not (np.issubdtype(data.dtype, np.number) or data.dtype == bool):
        raise ConfigError(f"registration: image must be a non-empty numeric array, got {data.dtype} {data.shape}")
    if data.dtype in (np.uint8, np.uint16):
        data = data.astype(np.float64) / float(np.iinfo(data.dtype).max)
    else:
        data = np.nan_to_num(data.astype(np.float64))
        peak = float(data.max())
        if peak > 1.0:
            data = data / peak
    return np.clip(data, 0.0, 1.0)


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"registration: {name} must be a positive integer, got {value!r}")
    return int(value)
