"""Image registration: an image <-> a ShapeGridWorld arrangement (Appendix A.1.1, Table A.3).

:func:`register` reads an image (a path or an array), resizes it to the render size
(``width * size`` x ``height * size`` px), averages its channels, optionally thins the strokes to
their skeleton, and correlates every grid cell with a disk kernel (the disk inscribed in the cell,
the pixel block a ShapeGridWorld object covers). Cells whose correlation exceeds
``threshold_ratio * max`` become objects, with grey value ``correlation / max``. With
``max_objects`` the cells are thinned to that many by farthest-point sampling, which keeps points
spread evenly along the strokes so that the shape stays readable. :func:`to_image` is the inverse:
it draws cells exactly as the environment renders them.
"""

from __future__ import annotations

import dataclasses
import os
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
             skeletonize: bool = False, invert: bool = False, max_objects: int | None = None,
             grey: bool = False, size: int = 8) -> Registration:
    """Register ``image`` (path or array; uint8/float; grey, RGB or RGBA; any size) to a grid (A.1.1).

    The expected image is white strokes on black unless ``invert`` (Table A.3). ``grey=False`` reads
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

    grey_image = _read_grey(image)
    if invert:
        grey_image = 1.0 - grey_image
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
        return Registration(np.zeros((0, 2), dtype=np.int64), np.zeros(0), width, height)
    rows, cols = np.nonzero(score > threshold_ratio * peak)
    cells = np.stack([cols, rows], axis=-1).astype(np.int64)
    values = score[rows, cols] / peak
    if max_objects is not None and len(cells) > max_objects:
        keep = np.sort(farthest_points(cells, max_objects, start=int(np.argmax(values))))
        cells, values = cells[keep], values[keep]
    if not grey:
        values = np.ones(len(cells))
    return Registration(cells, values, width, height)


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
    if values is not None and params.color:
        return core.render_cells(cells[None], np.asarray(values, dtype=np.float64)[None])[0]
    return core.render_cells(cells[None])[0]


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


def main(argv: list[str] | None = None) -> int:
    """``flatplay register IMAGE``: register an image to the grid and write the grid's render
    (``--out PNG``) and/or its cells (``--npz``: ``cells``, ``values``)."""
    parser = OneLineArgumentParser(prog="flatplay register", description=main.__doc__.split("\n")[0])
    parser.add_argument("image", help="image file (white strokes on black unless --invert)")
    parser.add_argument("--width", type=int, default=28)
    parser.add_argument("--height", type=int, default=28)
    parser.add_argument("--size", type=int, default=8, help="px per cell of the render")
    parser.add_argument("--threshold_ratio", type=float, default=0.0)
    parser.add_argument("--skeletonize", action="store_true")
    parser.add_argument("--invert", action="store_true", help="the image is dark strokes on light")
    parser.add_argument("--max_objects", type=int, default=None)
    parser.add_argument("--grey", action="store_true", help="keep grey values")
    parser.add_argument("--out", help="PNG of the registered grid (black on white)")
    parser.add_argument("--npz", help="write cells and values here")
    args = parser.parse_args(argv)
    for flag, path in (("--out", args.out), ("--npz", args.npz)):
        if path is not None:
            check_output_file(path, flag)  # before the work, not after it
    reg = register(args.image, width=args.width, height=args.height, threshold_ratio=args.threshold_ratio,
                   skeletonize=args.skeletonize, invert=args.invert, max_objects=args.max_objects,
                   grey=args.grey, size=args.size)
    if args.out:
        image = to_image(reg, {"width": args.width, "height": args.height, "size": args.size, "color": args.grey})
        with atomic_path(args.out, suffix=".png") as tmp:
            if not cv2.imwrite(str(tmp), image[..., ::-1]):
                raise FlatplayError(f"register: could not write --out {args.out!r}")
    if args.npz:
        write_npz(args.npz, cells=reg.cells, values=reg.values)
    print(f"{len(reg)} objects on a {args.width}x{args.height} grid")
    return 0
