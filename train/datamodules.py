"""LightningDataModules: labelled renders plus uniform-labelled random renders (Appendix E).

Both modules prepare everything in ``setup`` (deterministic by ``seed``) and keep it in memory.
A training batch is ``(x, target, labelled)``: ``target`` is the class index (-1 for a random image)
and ``labelled`` says which images carry a class; random images are trained towards the uniform
distribution (:func:`train.losses.regularized_loss`). Validation has two loaders: held-out labelled
images (true positives, index 0) and held-out random renders (false positives, index 1).

- :class:`DigitsGridDataModule` (flatnet): digits / MNIST / glyphs registered to ShapeGridWorld,
  preprocessed once with ``to_flatnet_tensor`` exactly as the scorer does at inference. With
  ``scrambled_size > 0`` it adds scrambled training digits (:mod:`flatplay.data.scrambled`) with
  soft targets; the training ``target`` then is a float ``[N, C]`` matrix (one-hot for digits,
  uniform for random images, the scrambled mix for scrambled digits; :func:`train.losses.regularized_loss`).
- :class:`ClipRendersDataModule` (CLIP): uint8 renders at the model's input size (grid digits or
  glyphs, Tangram figures with whole-figure augmentations, the true creations of any env of the
  env table, or a user ImageFolder); the module normalises them with the CLIP model's own statistics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from flatplay.data.arrangements import render_in_chunks
from flatplay.data.grid import grid_dataset, render_grid, source_categories
from flatplay.data.mnist import has_split
from flatplay.data.scrambled import scrambled_digits
from flatplay.data.splits import split_indices
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.figures import augment_figure, figure_names, figure_state
from flatplay.images import read_image
from flatplay.scorers.preprocess import to_flatnet_tensor

FLATNET_NORMALIZATION = {"mean": [0.5], "std": [0.5]}


def _loader(tensors: list[torch.Tensor], batch_size: int, shuffle: bool, num_workers: int, seed: int):
    generator = torch.Generator().manual_seed(seed) if shuffle else None
    return DataLoader(TensorDataset(*tensors), batch_size=batch_size, shuffle=shuffle, generator=generator,
                      num_workers=num_workers, persistent_workers=num_workers > 0)


def _batch(x: torch.Tensor, targets: np.ndarray | None) -> list[torch.Tensor]:
    """``[x, target, labelled]``; ``targets`` None marks random images (target -1)."""
    n = len(x)
    if targets is None:
        return [x, torch.full((n,), -1, dtype=torch.long), torch.zeros(n, dtype=torch.bool)]
    return [x, torch.as_tensor(targets, dtype=torch.long), torch.ones(n, dtype=torch.bool)]


def _cat(parts: list[list[torch.Tensor]]) -> list[torch.Tensor]:
    return [torch.cat([p[i] for p in parts]) for i in range(3)]


class DigitsGridDataModule(L.LightningDataModule):
    """Digits (or glyphs) on the ShapeGridWorld grid for flatnet (Appendix E, Table E.1).

    Args:
        source: ``"digits"`` (bundled, default), ``"mnist:PATH"`` (local IDX files) or ``"glyphs"``.
        env_params: ShapeGridWorld parameters the model will play with (grid, cell size, shape,
            invert, n_pixels); the labelled images are registered and drawn with exactly these.
        random_size: R, the number of uniform-labelled random arrangements added to training
            (Table E.1: 0, 10000, 60000).
        val_fraction: held-out share of the labelled data (MNIST uses its t10k files when present).
        val_random: number of held-out random arrangements (false positives).
        threshold_ratio, skeletonize: registration options (A.1.1).
        glyphs_per_class: samples per class for ``"glyphs"``.
        scrambled_size: number of scrambled training digits (0 = none, the default): a training digit
            with a fraction f ~ U(0, 1) of its cells moved to random free cells, target
            ``w * onehot + (1 - w) * uniform`` with ``w = (1 - f) ** scramble_power``; trained
            like the random images (cross-entropy to the target, no entropy term).
        scramble_power: exponent of the one-hot weight (1 = linear; larger = sharper fall-off).
        input_size: side of the network input (images are resized with ``to_flatnet_tensor``).
        batch_size: 128 in the thesis (Appendix E).
    """

    def __init__(self, source: str = "digits", env_params: dict[str, Any] | None = None, random_size: int = 0,
                 val_fraction: float = 0.2, val_random: int = 1000, threshold_ratio: float = 0.0,
                 skeletonize: bool = False, glyphs_per_class: int = 50, input_size: int = 28,
                 batch_size: int = 128, num_workers: int = 0, seed: int = 0, scrambled_size: int = 0,
                 scramble_power: float = 1.0):
        super().__init__()
        check(random_size >= 0, f"random_size must be >= 0, got {random_size}")
        check(scrambled_size >= 0, f"scrambled_size must be >= 0, got {scrambled_size}")
        check(scramble_power > 0, f"scramble_power must be > 0, got {scramble_power}")
        check(val_random >= 1, f"val_random must be >= 1, got {val_random}")
        check(batch_size >= 1, f"batch_size must be >= 1, got {batch_size}")
        check(input_size >= 8, f"input_size must be >= 8, got {input_size}")
        self.save_hyperparameters()
        self.core = make_core("shapegrid", **(env_params or {}))
        if source.startswith("mnist:"):
            check(Path(source[6:]).is_dir(), f"source: MNIST folder {source[6:]} does not exist",
                  FlatplayError)
            check(has_split(source[6:], "train"), f"source: {source[6:]} lacks train-images-idx3-ubyte[.gz] "
                  "or train-labels-idx1-ubyte[.gz]", FlatplayError)
        self.categories = source_categories(source)
        self._tensors: dict[str, list[torch.Tensor]] = {}
        self._grids: dict = {}  # registered datasets of this module (grid_dataset's cache)

    @property
    def num_classes(self) -> int:
        return len(self.categories)

    @property
    def normalization(self) -> dict[str, list[float]]:
        return FLATNET_NORMALIZATION

    def metadata(self) -> dict[str, Any]:
        """What a checkpoint records about its data: categories, render spec, normalisation."""
        return {"categories": list(self.categories), "render": {"env": "shapegrid", "params": self.core.params_dict()},
                "normalization": self.normalization}

    def to_input(self, images: np.ndarray) -> torch.Tensor:
        n = self.normalization
        return to_flatnet_tensor(images, self.hparams.input_size, n["mean"], n["std"], "cpu")

    def _grid(self, split: str = "train"):
        """The labelled source registered to the env grid (once per split for this module)."""
        h = self.hparams
        return grid_dataset(h.source, h.env_params, split=split, threshold_ratio=h.threshold_ratio,
                            skeletonize=h.skeletonize, glyphs_per_class=h.glyphs_per_class, seed=h.seed,
                            cache=self._grids)

    def _labelled(self, split: str, indices: np.ndarray | None = None) -> list[torch.Tensor]:
        ds = self._grid(split)
        idx = np.arange(len(ds)) if indices is None else indices
        x = torch.cat([self.to_input(im) for im in render_grid(self.core, ds.cells[idx], ds.values[idx])])
        return _batch(x, ds.labels[idx])

    def _random(self, n: int, seed: int) -> list[torch.Tensor]:
        states = self.core.reset(np.random.default_rng(seed), n)
        return _batch(torch.cat([self.to_input(im) for im in render_in_chunks(self.core, states)]), None)

    def _scrambled(self, split: str, indices: np.ndarray | None, n: int, seed: int) -> list[torch.Tensor]:
        """``[x, soft target [n, C], labelled False]``: scrambled copies of the training digits."""
        h = self.hparams
        ds = self._grid(split)
        idx = np.arange(len(ds)) if indices is None else indices
        p = self.core.params
        cells, values, targets, _ = scrambled_digits(ds.cells[idx], ds.labels[idx], n, self.num_classes,
                                                     int(p.width), int(p.height), seed, h.scramble_power,
                                                     ds.values[idx])
        x = torch.cat([self.to_input(im) for im in render_grid(self.core, cells, values)])
        return [x, torch.from_numpy(targets), torch.zeros(n, dtype=torch.bool)]

    def _soft(self, part: list[torch.Tensor]) -> list[torch.Tensor]:
        """An index-target part with its targets as probability rows (one-hot, uniform for -1)."""
        x, target, labelled = part
        c = self.num_classes
        soft = torch.full((len(x), c), 1.0 / c)
        soft[labelled] = torch.nn.functional.one_hot(target[labelled], c).float()
        return [x, soft, labelled]

    def setup(self, stage: str | None = None) -> None:
        if self._tensors:
            return
        h = self.hparams
        if h.source.startswith("mnist:") and has_split(h.source[6:], "test"):
            tr = None
            train_lab, val_lab = self._labelled("train"), self._labelled("test")
        else:
            n = len(self._grid())
            tr, va = split_indices(n, h.val_fraction, h.seed)
            train_lab, val_lab = self._labelled("train", tr), self._labelled("train", va)
        parts = [train_lab] + ([self._random(h.random_size, h.seed + 1)] if h.random_size else [])
        if h.scrambled_size:
            parts = [self._soft(p) for p in parts] + [self._scrambled("train", tr, h.scrambled_size, h.seed + 3)]
        self._tensors = {"train": _cat(parts), "val_tp": val_lab, "val_fp": self._random(h.val_random, h.seed + 2)}

    def train_dataloader(self):
        return _loader(self._tensors["train"], self.hparams.batch_size, True, self.hparams.num_workers, self.hparams.seed)

    def val_dataloader(self):
        h = self.hparams
        return [_loader(self._tensors[k], h.batch_size, False, h.num_workers, h.seed) for k in ("val_tp", "val_fp")]


class ClipRendersDataModule(L.LightningDataModule):
    """Labelled renders and uniform-labelled random renders for CLIP fine-tuning (3.2, Appendix E).

    Args:
        labelled: ``"digits"`` | ``"mnist:PATH"`` | ``"glyphs"`` (registered to ShapeGridWorld; needs
            ``env="shapegrid"``), ``"figures"`` (the Tangram figure library with whole-figure
            augmentations; needs ``env="tangram"``), ``"creations"`` (``creations_size`` true
            creations of the env's training split, ``core.true_creations``, labelled by
            ``core.creation_categories()``: any env that knows its creations), ``"folder:PATH"`` (an
            ImageFolder: one sub-folder per category, its name is the category), or ``"none"``
            (random renders only; then ``categories`` must be given).
        categories: category names; default: those of ``labelled``.
        env, env_params: the environment whose renders (and reset distribution) are used; any env
            of the env table (:func:`flatplay.envs.env_names`).
        random_size: random renders with uniform targets in training.
        image_size: side the renders are resized to (the CLIP model's input size).
        figure_augmentations: augmented copies per Tangram figure; ``max_shift`` (canvas units)
            and ``max_rotation`` (units of pi) bound the whole-figure translation and rotation.
        creations_size: how many true creations ``labelled="creations"`` draws.
    """

    def __init__(self, labelled: str = "digits", categories: list[str] | None = None, env: str = "shapegrid",
                 env_params: dict[str, Any] | None = None, random_size: int = 1000, val_fraction: float = 0.2,
                 val_random: int = 200, image_size: int = 224, glyphs_per_class: int = 20,
                 figure_augmentations: int = 16, max_shift: float = 0.05, max_rotation: float = 0.1,
                 batch_size: int = 32, num_workers: int = 0, seed: int = 0, creations_size: int = 200):
        super().__init__()
        check(random_size >= 0, f"random_size must be >= 0, got {random_size}")
        check(val_random >= 1, f"val_random must be >= 1, got {val_random}")
        check(creations_size >= 1, f"creations_size must be >= 1, got {creations_size}")
        grid = labelled in ("digits", "glyphs") or labelled.startswith("mnist:")
        check(grid or labelled in ("figures", "creations", "none") or labelled.startswith("folder:"),
              f"labelled must be 'digits', 'mnist:PATH', 'glyphs', 'figures', 'creations', 'folder:PATH' or "
              f"'none', got {labelled!r}")
        self.core = make_core(env, **(env_params or {}))
        check(not grid or env == "shapegrid", f"labelled={labelled!r} is drawn on ShapeGridWorld: set env='shapegrid'")
        check(labelled != "figures" or env == "tangram", "labelled='figures' is drawn in Tangram: set env='tangram'")
        self.save_hyperparameters()
        self.categories = list(categories) if categories else self._default_categories()
        check(len(self.categories) >= 2, "categories: need at least two categories")
        self._tensors: dict[str, list[torch.Tensor]] = {}

    def _default_categories(self) -> list[str]:
        lab = self.hparams.labelled
        if lab == "none":
            raise ConfigError("categories must be given when labelled='none'")
        if lab == "figures":
            return figure_names()
        if lab == "creations":
            return list(self.core.creation_categories())
        if lab.startswith("folder:"):
            return sorted(p.name for p in _folder(lab[7:]).iterdir() if p.is_dir())
        return source_categories(lab)

    @property
    def num_classes(self) -> int:
        return len(self.categories)

    def metadata(self) -> dict[str, Any]:
        render = None if self.hparams.labelled.startswith("folder:") else {
            "env": self.hparams.env, "params": self.core.params_dict()}
        return {"categories": list(self.categories), "render": render}

    def _resize(self, images: np.ndarray) -> np.ndarray:
        s = self.hparams.image_size
        if images.shape[1:3] == (s, s):
            return images
        return np.stack([cv2.resize(im, (s, s), interpolation=cv2.INTER_AREA) for im in images]) if len(images) \
            else np.zeros((0, s, s, 3), np.uint8)

    def _labelled_images(self) -> tuple[np.ndarray, np.ndarray]:
        h = self.hparams
        lab = h.labelled
        if lab == "none":
            return np.zeros((0, h.image_size, h.image_size, 3), np.uint8), np.zeros(0, np.int64)
        if lab == "figures":
            return self._figure_images()
        if lab == "creations":
            return self._creation_images()
        if lab.startswith("folder:"):
            return _read_image_folder(lab[7:], self.categories, h.image_size)
        ds = grid_dataset(lab, h.env_params, glyphs_per_class=h.glyphs_per_class, seed=h.seed)
        index = {c: i for i, c in enumerate(ds.categories)}
        missing = [c for c in self.categories if c not in index]
        check(not missing, f"categories {missing} are not classes of labelled={lab!r}")
        keep = np.isin(ds.labels, [index[c] for c in self.categories])
        remap = {index[c]: i for i, c in enumerate(self.categories)}
        images = np.concatenate([self._resize(im) for im in render_grid(self.core, ds.cells[keep], ds.values[keep])])
        return images, np.array([remap[int(l)] for l in ds.labels[keep]], dtype=np.int64)

    def _figure_images(self) -> tuple[np.ndarray, np.ndarray]:
        h = self.hparams
        rng = np.random.default_rng(h.seed)
        states, labels = [], []
        for label, name in enumerate(self.categories):
            base = np.asarray(figure_state(name, self.core), dtype=np.float64)
            states.append(base)
            labels.append(label)
            for _ in range(h.figure_augmentations):
                states.append(augment_figure(base, rng, h.max_shift, h.max_rotation))
                labels.append(label)
        return self._resize(self.core.render(np.stack(states))), np.array(labels, dtype=np.int64)

    def _creation_images(self) -> tuple[np.ndarray, np.ndarray]:
        """The env's true creations of its training split whose label is one of the categories."""
        h = self.hparams
        states, names = self.core.true_creations(np.random.default_rng(h.seed), h.creations_size, split="train")
        index = {c: i for i, c in enumerate(self.categories)}
        keep = [k for k, name in enumerate(names) if name in index]
        check(keep, f"labelled='creations': no true creation of env {h.env!r} is one of the categories "
                    f"{self.categories}")
        images = np.concatenate([self._resize(im) for im in render_in_chunks(self.core, np.asarray(states)[keep])])
        return images, np.array([index[names[k]] for k in keep], dtype=np.int64)

    def _random(self, n: int, seed: int) -> list[torch.Tensor]:
        states = self.core.reset(np.random.default_rng(seed), n)
        images = [self._resize(im) for im in render_in_chunks(self.core, states)] if n else [self._resize(
            np.zeros((0, *self.core.image_shape), np.uint8))]
        return _batch(torch.from_numpy(np.concatenate(images)), None)

    def setup(self, stage: str | None = None) -> None:
        if self._tensors:
            return
        h = self.hparams
        images, labels = self._labelled_images()
        parts_train, val_tp = [], None
        if len(images) >= 2:
            tr, va = split_indices(len(images), h.val_fraction, h.seed)
            parts_train.append(_batch(torch.from_numpy(images[tr]), labels[tr]))
            val_tp = _batch(torch.from_numpy(images[va]), labels[va])
        if h.random_size:
            parts_train.append(self._random(h.random_size, h.seed + 1))
        check(parts_train, "ClipRendersDataModule: no training data (labelled='none' and random_size=0)")
        self._tensors = {"train": _cat(parts_train), "val_fp": self._random(h.val_random, h.seed + 2)}
        if val_tp is not None:
            self._tensors["val_tp"] = val_tp

    def train_dataloader(self):
        h = self.hparams
        return _loader(self._tensors["train"], h.batch_size, True, h.num_workers, h.seed)

    def val_dataloader(self):
        h = self.hparams
        keys = [k for k in ("val_tp", "val_fp") if k in self._tensors]
        return [_loader(self._tensors[k], h.batch_size, False, h.num_workers, h.seed) for k in keys]


def _folder(path: str) -> Path:
    folder = Path(path)
    if not folder.is_dir():
        raise FlatplayError(f"labelled: image folder {folder} does not exist")
    return folder


def _read_image_folder(path: str, categories: list[str], size: int) -> tuple[np.ndarray, np.ndarray]:
    """An ImageFolder: ``PATH/<category>/*.png|jpg``; returns RGB ``uint8 [N, size, size, 3]`` and labels."""
    folder = _folder(path)
    images, labels = [], []
    for label, name in enumerate(categories):
        sub = folder / name
        files = sorted(f for f in sub.glob("*") if f.suffix.lower() in (".png", ".jpg", ".jpeg", ".gif", ".bmp")) \
            if sub.is_dir() else []
        check(files, f"labelled: {sub} has no images (.png/.jpg) for category {name!r}", FlatplayError)
        for f in files:
            im = read_image(f, "rgb", what="labelled")  # flatplay.images: alpha on white, 16-bit by 65535
            images.append(cv2.resize(im, (size, size), interpolation=cv2.INTER_AREA))
            labels.append(label)
    return np.stack(images), np.array(labels, dtype=np.int64)
