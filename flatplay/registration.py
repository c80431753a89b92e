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

import argparse
import dataclasses
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from flatplay.atomic import atomic_path, check_output_file, write_npz
from flatplay.envs.shapegrid import ShapeGridCore, ShapeGridParams
from flatplay.errors import ConfigError, FlatplayError, OneLineArgumentParser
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
        return ShapeGridParams(**fields)


def register(image: Any, *, width: int = 28, height: int = 28, threshold_ratio: float = 0.0,
             skeletonize: bool = False, invert: bool | str = False, max_objects: int | None = None,
             grey: bool = False, size: int = 8, fit: bool = False) -> Registration:
    """Register ``image`` (path or array; uint8/float; grey, RGB or RGBA; any size) to a grid (A.1.1).

    The expected image is white strokes on black unless ``invert`` (Table A.3); ``invert="auto"``
    decides from the image (:func:`dark_on_light`). ``fit`` frames the strokes like the training
    digits before registering (:func:`fit_strokes`); without it the whole image is resized to
    the grid. ``grey=False`` reads
    the image as binary (Table A.3's mode "1": grey level > 0.5 after resizing) and gives objects of
    value 1; ``grey=True`` keeps grey levels and values ``correlation / max``. ``threshold_ratio``
    (Table A.3, default 0: every cell the strokes touch) keeps cells whose disk correlation exceeds
    that fraction of the maximum. ``max_objects`` caps the number of objects (farthest-
    point sampling from the strongest cell). ``size`` is the render size of one cell in px.
    Returns cells in raster order (row by row).
    """
    width = _positive_int("width", width)
    height = _positive_int("height", height)
    size = _positive_int("size", size)
    if not isinstance(threshold_ratio, (int, float)) or not 0.0 <= threshold_ratio < 1.0:
        raise ConfigError(f"registration: threshold_ratio must lie in [0, 1), got {threshold_ratio!r}")
    if max_objects is not None:
        max_objects = _positive_int("max_objects", max_objects)
    if not (isinstance(invert, bool) or invert == "auto"):
        raise ConfigError(f"registration: invert must be True, False or 'auto', got {invert!r}")

    grey_image = _read_grey(image)
    inverted = dark_on_light(grey_image) if invert == "auto" else bool(invert)
    if inverted:
        grey_image = 1.0 - grey_image
    if fit:
        canvas = fit_strokes(grey_image, width * size, height * size)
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
        params = ShapeGridParams()
    elif isinstance(params, dict):
        params = ShapeGridParams(**{"n_pixels": 1, **params})
    core = ShapeGridCore(params)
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


def fit_strokes(grey: np.ndarray, out_width: int, out_height: int) -> np.ndarray:
    """Frame light strokes ``grey [h, w]`` (in [0, 1], on a darker background) like the training digits:
    float ``[out_height, out_width]`` in [0, 1].

    Levels are stretched so that the background (the median of the outer ring) becomes 0 and the
    ink (the brightest 3 x 3 mean, so one hot pixel does not count) 1; the bounding box of the
    stroke pixels (> 0.5 after stretching, the level registration binarises at) is cropped and
    scaled, aspect kept, until it touches the output's border (scikit-learn's digits fill the height
    of their 8 x 8 frame: 1792 of 1797 span all 8 rows), centred. An image without strokes gives
    zeros."""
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


GRID_ENV = ShapeGridCore.name  # the env whose renders images are registered to


def register_to_grid(image: Any, params: Any, *, invert: bool | str = "auto", fit: bool = True) -> GridImage:
    """``image`` (path or array) registered to the grid of ``params`` (a ShapeGridParams or its dict,
    e.g. a scorer's metadata ``render.params``) and drawn by that env: the grid's width, height and
    cell size, at most ``n_pixels`` objects, grey values with ``color``, shape and inversion of the
    env's renders; polarity detected (``invert="auto"``) and strokes framed like the training digits
    (``fit``) unless told otherwise.

    An image that already is a render of this grid (:func:`is_render`: e.g. a run's ``final.png``
    or ``flatplay register``'s output) is returned unchanged."""
    params = _grid_params(params)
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
    params = _grid_params(params)
    image = np.asarray(image)
    s, h, w = params.size, params.height, params.width
    if image.shape != (h * s, w * s, 3) or image.dtype != np.uint8:
        return False
    bg = 255 if params.invert else 0
    sprite = to_image(np.zeros((1, 2), dtype=np.int64), params)[:s, :s, 0] != bg
    blocks = image.reshape(h, s, w, s, 3).transpose(0, 2, 1, 3, 4)  # [h, w, s, s, 3]
    inside, outside = blocks[:, :, sprite], blocks[:, :, ~sprite]   # [h, w, k, 3]
    return bool((outside == bg).all() and (inside == inside[:, :, :1, :1]).all())


def _grid_params(params: Any) -> ShapeGridParams:
    if isinstance(params, ShapeGridParams):
        return params
    if isinstance(params, dict):
        try:
            return ShapeGridParams(**params)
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


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"registration: {name} must be a positive integer, got {value!r}")
    return int(value)


POLARITIES = {"auto": "auto", "light-on-dark": False, "dark-on-light": True}


def build_parser() -> argparse.ArgumentParser:
    defaults = ShapeGridParams()
    p = OneLineArgumentParser(
        prog="flatplay register",
        description="Register an image on the ShapeGridWorld grid (Appendix A.1.1) and write the grid's "
                    "render: polarity detected, strokes framed like the training digits, at most the "
                    "env's object count, farthest-point sampled along the strokes.")
    p.add_argument("image", metavar="IMAGE", help="image file (PNG, JPEG, GIF), any size, either polarity")
    p.add_argument("--out", metavar="PNG",
                   help="where to write the render of the registered grid (default: IMAGE's name + "
                        "'_registered.png' in the current folder)")
    p.add_argument("--npz", metavar="FILE", help="also write the cells (x = column, y = row) and grey values here")
    p.add_argument("--scorer", metavar="SPEC",
                   help="take the grid (width, height, cell size, object cap, colour, inversion) from the "
                        "metadata of this reward model, e.g. builtin:digits: what flatplay score does")
    p.add_argument("--width", type=int, default=None, help=f"grid columns (default {defaults.width})")
    p.add_argument("--height", type=int, default=None, help=f"grid rows (default {defaults.height})")
    p.add_argument("--size", type=int, default=None, help=f"px per cell of the render (default {defaults.size})")
    p.add_argument("--max-objects", type=int, default=None, metavar="N",
                   help=f"at most N objects, spread along the strokes by farthest-point sampling (default: the "
                        f"env's n_pixels, {defaults.n_pixels}); 0: every cell the strokes touch")
    p.add_argument("--max_objects", type=int, dest="max_objects", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    p.add_argument("--threshold-ratio", type=float, default=0.0, metavar="R",
                   help="keep cells whose disk correlation exceeds R times the strongest (Table A.3; "
                        "default 0: every cell the strokes touch)")
    p.add_argument("--threshold_ratio", type=float, dest="threshold_ratio", default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS)
    p.add_argument("--polarity", choices=tuple(POLARITIES), default="auto",
                   help="'auto' (default): detected from the image; 'light-on-dark': white strokes on black "
                        "(MNIST); 'dark-on-light': ink on paper")
    p.add_argument("--invert", dest="polarity", action="store_const", const="dark-on-light",
                   help="the same as --polarity dark-on-light")
    p.add_argument("--no-fit", dest="fit", action="store_false",
                   help="keep the image's framing (default: crop to the strokes and scale them, aspect kept, "
                        "to fill the grid, as the training digits do)")
    p.add_argument("--skeletonize", action="store_true", help="thin the strokes to their skeleton first")
    p.add_argument("--grey", action="store_true",
                   help="keep grey values (objects of value correlation / max; default: binary, value 1)")
    return p


def _grid_of(args: argparse.Namespace) -> tuple[ShapeGridParams, int | None]:
    """The grid to register to and the object cap: the scorer's (``--scorer``) or the env defaults,
    with explicit options on top."""
    params: dict[str, Any] = {}
    if args.scorer:
        from flatplay.scorers import load_scorer  # torch: only when a model is named

        render = load_scorer(args.scorer).meta.get("render") or {}
        if render.get("env") != GRID_ENV:
            raise ConfigError(f"--scorer: {args.scorer} was not trained on {ShapeGridCore.title} renders "
                              f"(its metadata has no render of env {GRID_ENV!r})")
        params = dict(render["params"])
    for key in ("width", "height", "size"):
        value = getattr(args, key)
        if value is not None:
            params[key] = _positive_int(f"--{key}", value)
    if args.grey:
        params["color"] = True
    cap = int(params.get("n_pixels", ShapeGridParams().n_pixels))
    if args.max_objects is not None:
        if args.max_objects < 0:
            raise ConfigError(f"--max-objects must be >= 0 (0: no cap), got {args.max_objects}")
        cap = args.max_objects
    params.update(n_pixels=1, initial_cells=None, initial_values=None)  # only the drawing settings
    return _grid_params(params), (cap or None)


def main(argv: list[str] | None = None) -> int:
    """``flatplay register IMAGE``: register an image to the grid and write the grid's render
    (``--out PNG``, by default ``<IMAGE stem>_registered.png`` in the current folder) and optionally
    its cells (``--npz``: ``cells``, ``values``); prints what was done and where it went."""
    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out is not None else Path(Path(args.image).stem + "_registered.png")
    for flag, path in (("--out", out), ("--npz", args.npz)):
        if path is not None:
            check_output_file(path, flag)  # before the work, not after it
    grid, cap = _grid_of(args)
    reg = register(args.image, width=grid.width, height=grid.height, threshold_ratio=args.threshold_ratio,
                   skeletonize=args.skeletonize, invert=POLARITIES[args.polarity], max_objects=cap,
                   grey=grid.color, size=grid.size, fit=args.fit)
    image = to_image(reg, grid)
    with atomic_path(out, suffix=".png") as tmp:
        if not cv2.imwrite(str(tmp), image[..., ::-1]):
            raise FlatplayError(f"register: could not write --out {str(out)!r}")
    if args.npz:
        write_npz(args.npz, cells=reg.cells, values=reg.values)
    detected = " (detected)" if args.polarity == "auto" else ""
    how = [f"dark strokes on light{detected}: inverted" if reg.inverted else f"light strokes on dark{detected}",
           "strokes fitted to the grid" if args.fit else "framing kept",
           f"at most {cap} objects" if cap else "no object cap"]
    print(f"{len(reg)} objects on a {grid.width}x{grid.height} grid ({'; '.join(how)}) -> {out}"
          + (f" and {args.npz}" if args.npz else ""))
    return 0
