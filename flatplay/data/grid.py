"""Labelled images on the ShapeGridWorld grid: what the environment would draw for a digit or glyph.

Each source image (white strokes on black) is registered to the grid (Appendix A.1.1) with the same
width, height and object cap (``n_pixels``) as the environment config, and drawn with
``ShapeGridCore.render_cells``, so that cell size, shape, inversion and grey values match the env
exactly. Registering is the slow part; a caller that needs the same dataset more than once passes a
dict as ``cache`` and gets it registered once (there is no module-level cache).

:func:`split_cells` is the held-out (or training) part of a source as the comparison's true
creations use it: the split of :func:`flatplay.data.splits.split_indices`, the one training uses.

Sources: ``"digits"`` (scikit-learn's bundled digits, the default), ``"mnist:PATH"`` (local IDX
files, :mod:`flatplay.data.mnist`) and ``"glyphs"`` (0-9 A-Z from matplotlib's fonts).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from flatplay.errors import ConfigError, check

SPLITS = ("heldout", "train")


@dataclass(frozen=True)
class GridDataset:
    """Registered labelled images: ``cells int [N, n, 2]`` (-1 = absent), ``values [N, n]``, labels."""

    cells: np.ndarray
    values: np.ndarray
    labels: np.ndarray
    categories: list[str]

    def __len__(self) -> int:
        return len(self.labels)


def load_source(source: str, *, split: str = "train", glyphs_per_class: int = 50,
                seed: int = 0, first: int | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(images uint8 [N, h, w], labels, categories)`` of a labelled source (white on black);
    ``first``: only its first N images (MNIST: of the split's files)."""
    if first is not None:
        images, labels, categories = load_source(source, split=split, glyphs_per_class=glyphs_per_class, seed=seed)
        check(not isinstance(first, bool) and isinstance(first, (int, np.integer)) and 1 <= first <= len(images),
              f"first must be an integer in [1, {len(images)}] (the images of {source!r}), got {first!r}")
        return images[:first], labels[:first], categories
    from flatplay.data.digits import DIGIT_CATEGORIES, load_bundled_digits

    if source == "digits":
        images, labels = load_bundled_digits()
        return images, labels, DIGIT_CATEGORIES
    if source.startswith("mnist:"):
        from flatplay.data.mnist import load_mnist

        images, labels = load_mnist(source[len("mnist:"):], split)
        return images, labels, DIGIT_CATEGORIES
    if source == "glyphs":
        from flatplay.data.glyphs import GLYPH_CATEGORIES, render_glyphs

        images, labels = render_glyphs(glyphs_per_class, seed=seed)
        return images, labels, GLYPH_CATEGORIES
    raise ConfigError(f"source must be 'digits', 'mnist:PATH' or 'glyphs', got {source!r}")


def source_categories(source: str) -> list[str]:
    """The class names of a labelled source, without loading it."""
    if source == "digits" or source.startswith("mnist:"):
        from flatplay.data.digits import DIGIT_CATEGORIES

        return list(DIGIT_CATEGORIES)
    if source == "glyphs":
        from flatplay.data.glyphs import GLYPH_CATEGORIES

        return list(GLYPH_CATEGORIES)
    raise ConfigError(f"source must be 'digits', 'mnist:PATH' or 'glyphs', got {source!r}")


def register_images(images: np.ndarray, core, *, threshold_ratio: float = 0.0,
                    skeletonize: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Register each image to ``core``'s grid (A.1.1): ``(cells int [N, n, 2], values [N, n])``,
    ``n = n_pixels``, padded with -1 where an image lights fewer cells."""
    from flatplay.registration import register

    p = core.params
    n = int(p.n_pixels)
    cells = np.full((len(images), n, 2), -1, dtype=np.int64)
    values = np.zeros((len(images), n), dtype=np.float64)
    for i, image in enumerate(images):
        reg = register(image, width=int(p.width), height=int(p.height), threshold_ratio=threshold_ratio,
                       skeletonize=skeletonize, invert=False, max_objects=n, grey=bool(p.color),
                       size=int(p.size))
        k = min(len(reg.cells), n)
        cells[i, :k] = reg.cells[:k]
        values[i, :k] = reg.values[:k]
    return cells, values


def grid_dataset(source: str, env_params: dict[str, Any] | None = None, *, split: str = "train",
                 threshold_ratio: float = 0.0, skeletonize: bool = False, glyphs_per_class: int = 50,
                 seed: int = 0, cache: dict | None = None, first: int | None = None) -> GridDataset:
    """The labelled ``source`` registered to the ShapeGridWorld of ``env_params`` (``first``: only
    its first N images, :func:`load_source`).

    With a dict as ``cache`` the result is kept there under a key of every argument, and a later
    call with the same arguments and the same dict returns the same object without registering
    again.
    """
    from flatplay.envs import make_core

    core = make_core("shapegrid", **(env_params or {}))
    key = json.dumps([source, split, core.params_dict(), threshold_ratio, skeletonize,
                      glyphs_per_class if source == "glyphs" else None, seed if source == "glyphs" else None]
                     + ([first] if first is not None else []), sort_keys=True, default=str)
    if cache is not None and key in cache:
        return cache[key]
    images, labels, categories = load_source(source, split=split, glyphs_per_class=glyphs_per_class, seed=seed,
                                             first=first)
    cells, values = register_images(images, core, threshold_ratio=threshold_ratio, skeletonize=skeletonize)
    ds = GridDataset(cells, values, labels, list(categories))
    if cache is not None:
        cache[key] = ds
    return ds


def split_cells(core, split: str = "heldout", *, source: str = "digits", val_fraction: float = 0.2,
                split_seed: int = 0, threshold_ratio: float = 0.0,
                skeletonize: bool = False) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """One split of ``source`` registered to ``core``'s grid: ``(cells [N, n, 2], values [N, n], names)``.

    ``"heldout"`` is the validation part of :func:`flatplay.data.splits.split_indices` with
    ``(val_fraction, split_seed)`` (for ``mnist:PATH`` of its t10k files), ``"train"`` the rest of
    the training files: the held-out digits a model trained with the same settings never saw.
    """
    from flatplay.data.splits import split_indices

    check(split in SPLITS, f"split must be one of {list(SPLITS)}, got {split!r}")
    ds = grid_dataset(source, core.params_dict(), split="test" if split == "heldout" else "train",
                      threshold_ratio=threshold_ratio, skeletonize=skeletonize)
    train, held = split_indices(len(ds), val_fraction, split_seed)
    idx = held if split == "heldout" else train
    return ds.cells[idx], ds.values[idx], [ds.categories[int(l)] for l in ds.labels[idx]]


def render_grid(core, cells: np.ndarray, values: np.ndarray | None = None, chunk: int = 512):
    """Yield ``uint8 [k, h, w, 3]`` renders of registered cells, ``chunk`` images at a time."""
    grey = bool(core.params.color)
    for start in range(0, len(cells), chunk):
        v = values[start:start + chunk] if grey and values is not None else None
        yield core.render_cells(cells[start:start + chunk], v)
