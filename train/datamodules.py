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
from flatplay.data.mnist import ensure_mnist, has_split, mnist_folder
from flatplay.data.scrambled import scrambled_digits, stray_digits
from flatplay.data.splits import split_indices
from flatplay.envs import make_core
from flatplay.errors import ConfigError, FlatplayError, check
from flatplay.figures import (assembly_weight, augment_figure, category_figures, category_likeness,
                              displace_pieces, figure_bounds, figure_categories, figure_state, jitter_pieces,
                              legal, mirror_figure, move_group, nudged_figures, piece_area_fractions,
                              place_figure)
from flatplay.images import read_image
from flatplay.npz import load_npz
from flatplay.scorers.base import states_logits
from flatplay.scorers.preprocess import check_crop, content_crop, to_clip_tensor, to_flatnet_tensor
from train.resume import SeededShuffle

FLATNET_NORMALIZATION = {"mean": [0.5], "std": [0.5]}


def _loader(tensors: list[torch.Tensor], batch_size: int, shuffle: bool, num_workers: int,
            generator: torch.Generator | None = None):
    """``generator``: the training shuffle's (:class:`train.resume.SeededShuffle`, saved in checkpoints)."""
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


def _soft(part: list[torch.Tensor], width: int) -> list[torch.Tensor]:
    """An index-target part with its targets as probability rows ``[n, width]``: one-hot for a class
    index, uniform for -1 (a random image)."""
    x, target, labelled = part
    soft = torch.full((len(x), width), 1.0 / width)
    known = target >= 0
    soft[known] = torch.nn.functional.one_hot(target[known], width).float()
    return [x, soft, labelled]


def read_negatives(path: str, core: Any) -> np.ndarray:
    """``states [N, D]`` of one ``negatives`` file (``.npz`` with a ``states`` array, e.g. from
    ``scripts/mine_states.py`` or ``flatplay judge --false-positives``), checked against ``core``'s
    env (one-line errors)."""
    file = Path(path)
    check(file.is_file(), f"negatives: {path} does not exist")
    try:
        arrays = load_npz(file, ())
    except FlatplayError as e:
        raise ConfigError(f"negatives: {e}") from None
    check("states" in arrays, f"negatives: {path} has no 'states' array (keys: {sorted(arrays)})")
    check(np.issubdtype(arrays["states"].dtype, np.number),
          f"negatives: {path}: 'states' holds {arrays['states'].dtype}, not numbers")
    states = arrays["states"].astype(np.float64)
    env = str(arrays["env"]) if "env" in arrays else None
    check(env in (None, "", core.name), f"negatives: {path} holds {env} states, not {core.name}")
    check(states.ndim == 2 and states.shape[1] == core.state_dim and len(states) > 0,
          f"negatives: {path} holds states of shape {list(states.shape)}, not [N > 0, {core.state_dim}]")
    check(bool(np.isfinite(states).all()), f"negatives: {path} holds non-finite values")
    return states


class DigitsGridDataModule(SeededShuffle, L.LightningDataModule):
    """Digits (or glyphs) on the ShapeGridWorld grid for flatnet (Appendix E, Table E.1).

    Args:
        source: ``"digits"`` (bundled, default), ``"mnist:PATH"`` (MNIST's IDX files in PATH or in
            torchvision's layout PATH/MNIST/raw; :mod:`flatplay.data.mnist`) or ``"glyphs"``.
        download: with ``"mnist:PATH"`` and no files there, download MNIST into PATH/MNIST/raw
            through torchvision's ``MNIST`` class first.
        train_first: train on the first N labelled training images only (MNIST: the first N of
            the training files, the same from any copy that starts with the official images).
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
        negatives: ``.npz`` files of ShapeGridWorld states (``states [N, D]``), each drawn once and
            given a uniform target like the random arrangements: hard negatives, e.g. the states
            free play with an earlier model reached (``scripts/mine_states.py``: no judge involved).
        negatives_target: ``"uniform"`` (default) or a reward-model spec (``load_scorer``: a file,
            ``builtin:NAME``, ``ensemble:A,B,C``) whose belief, its softmax at temperature 1, becomes each
            negative's soft target (trained like the scrambled digits): the states an earlier model's
            free play reached, labelled by what a less easily fooled model (an ensemble) believes of
            them, not "no digit" for all, real digits among them included.
        stray_size: training digits with ``k ~ U{1..stray_max}`` cells moved at least
            ``stray_min_dist`` cells away from the digit (stray dots), soft targets like the scrambled
            digits with ``w = (1 - k / m) ** stray_power`` (:func:`flatplay.data.scrambled.stray_digits`):
            a digit with a dot far from its strokes is much less of a digit.
        scramble_ramp, stray_ramp: grade the scrambled / stray digits' moved cells by distance
            (:func:`flatplay.data.scrambled.graded_fractions`): a moved cell counts
            ``min(1, (d - 1) / ramp)`` of a cell, ``d`` its distance in cells from the nearest cell
            that stayed, so the target rises as a dot comes back to the strokes (``null``: every
            moved cell counts 1, the default). With ``stray_min_dist: 1`` strays land anywhere.
        input_size: side of the network input (images are resized with ``to_flatnet_tensor``).
        batch_size: 128 in the thesis (Appendix E).
    """

    def __init__(self, source: str = "digits", env_params: dict[str, Any] | None = None, random_size: int = 0,
                 val_fraction: float = 0.2, val_random: int = 1000, threshold_ratio: float = 0.0,
                 skeletonize: bool = False, glyphs_per_class: int = 50, input_size: int = 28,
                 batch_size: int = 128, num_workers: int = 0, seed: int = 0, scrambled_size: int = 0,
                 scramble_power: float = 1.0, download: bool = False, train_first: int | None = None,
                 negatives: list[str] | None = None, stray_size: int = 0, stray_max: int = 3,
                 stray_power: float = 12.0, stray_min_dist: float = 4.0, negatives_target: str = "uniform",
                 scramble_ramp: float | None = None, stray_ramp: float | None = None):
        super().__init__()
        check(random_size >= 0, f"random_size must be >= 0, got {random_size}")
        check(train_first is None or train_first >= 1, f"train_first must be >= 1 or null, got {train_first}")
        check(not download or source.startswith("mnist:"), "download: true needs source 'mnist:PATH'")
        check(scrambled_size >= 0, f"scrambled_size must be >= 0, got {scrambled_size}")
        check(scramble_power > 0, f"scramble_power must be > 0, got {scramble_power}")
        check(stray_size >= 0 and stray_max >= 1 and stray_power > 0 and stray_min_dist >= 1,
              f"stray_size must be >= 0, stray_max >= 1, stray_power > 0 and stray_min_dist >= 1, got "
              f"{stray_size}, {stray_max}, {stray_power}, {stray_min_dist}")
        for name, ramp in (("scramble_ramp", scramble_ramp), ("stray_ramp", stray_ramp)):
            check(ramp is None or (isinstance(ramp, (int, float)) and not isinstance(ramp, bool) and ramp > 0),
                  f"{name} must be a number > 0 or null, got {ramp!r}")
        check(val_random >= 1, f"val_random must be >= 1, got {val_random}")
        check(batch_size >= 1, f"batch_size must be >= 1, got {batch_size}")
        check(input_size >= 8, f"input_size must be >= 8, got {input_size}")
        check(isinstance(negatives_target, str) and negatives_target.strip(),
              f"negatives_target must be 'uniform' or a reward-model spec, got {negatives_target!r}")
        check(negatives_target == "uniform" or negatives,
              "negatives_target other than 'uniform' labels the negatives: give data.negatives too")
        self.save_hyperparameters()
        self.core = make_core("shapegrid", **(env_params or {}))
        self._negative_states = [read_negatives(path, self.core) for path in (negatives or [])]
        if source.startswith("mnist:") and not download:
            try:
                mnist_folder(source[6:], "train")
            except FlatplayError as e:
                raise FlatplayError(f"source: {e}") from None
        self.categories = source_categories(source)
        self._teacher = None if negatives_target == "uniform" else self._load_teacher(negatives_target)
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
                            cache=self._grids, first=h.train_first if split == "train" else None)

    def _labelled(self, split: str, indices: np.ndarray | None = None) -> list[torch.Tensor]:
        ds = self._grid(split)
        idx = np.arange(len(ds)) if indices is None else indices
        x = torch.cat([self.to_input(im) for im in render_grid(self.core, ds.cells[idx], ds.values[idx])])
        return _batch(x, ds.labels[idx])

    def _random(self, n: int, seed: int) -> list[torch.Tensor]:
        states = self.core.reset(np.random.default_rng(seed), n)
        return _batch(torch.cat([self.to_input(im) for im in render_in_chunks(self.core, states)]), None)

    def _load_teacher(self, spec: str):
        """The reward model whose belief labels the negatives (one-line errors; same categories)."""
        from flatplay.scorers import load_scorer

        try:
            teacher = load_scorer(spec)
        except FlatplayError as e:
            raise ConfigError(f"negatives_target: {e}") from None
        check(list(teacher.categories) == list(self.categories),
              f"negatives_target: {spec} has categories {list(teacher.categories)}, the data {list(self.categories)}")
        return teacher

    def _negatives(self) -> list[torch.Tensor]:
        """The negative states as one part: uniform targets (index -1), or with a teacher its softmax
        belief as soft targets (``[x, [n, C], labelled False]``)."""
        states = np.concatenate(self._negative_states)
        x = torch.cat([self.to_input(im) for im in render_in_chunks(self.core, states)])
        if self._teacher is None:
            return _batch(x, None)
        z = states_logits(self._teacher, self.core, states)
        return [x, torch.softmax(torch.as_tensor(z, dtype=torch.float64), -1).float(),
                torch.zeros(len(x), dtype=torch.bool)]

    def _soft_digits(self, split: str, indices: np.ndarray | None, make, **options) -> list[torch.Tensor]:
        """``[x, soft target [n, C], labelled False]``: copies of the training digits with cells moved,
        ``make`` (:func:`flatplay.data.scrambled.scrambled_digits` or ``stray_digits``) called with
        ``options`` (``n``, ``seed``, ...)."""
        ds = self._grid(split)
        idx = np.arange(len(ds)) if indices is None else indices
        p = self.core.params
        cells, values, targets, _ = make(ds.cells[idx], ds.labels[idx], num_classes=self.num_classes,
                                         width=int(p.width), height=int(p.height), values=ds.values[idx], **options)
        x = torch.cat([self.to_input(im) for im in render_grid(self.core, cells, values)])
        return [x, torch.from_numpy(targets), torch.zeros(len(x), dtype=torch.bool)]

    def setup(self, stage: str | None = None) -> None:
        if self._tensors:
            return
        h = self.hparams
        if h.source.startswith("mnist:") and h.download:
            ensure_mnist(h.source[6:], download=True)
        if h.source.startswith("mnist:") and has_split(h.source[6:], "test"):
            tr = None
            train_lab, val_lab = self._labelled("train"), self._labelled("test")
        else:
            n = len(self._grid())
            tr, va = split_indices(n, h.val_fraction, h.seed)
            train_lab, val_lab = self._labelled("train", tr), self._labelled("train", va)
        parts = [train_lab] + ([self._random(h.random_size, h.seed + 1)] if h.random_size else [])
        negatives = [self._negatives()] if self._negative_states else []
        self._teacher = None  # its belief is in the targets now; the module holds no model past setup
        if h.negatives_target == "uniform":
            parts, negatives = parts + negatives, []
        if h.scrambled_size or h.stray_size or negatives:
            parts = [_soft(p, self.num_classes) for p in parts] + negatives
            if h.scrambled_size:
                parts.append(self._soft_digits("train", tr, scrambled_digits, n=h.scrambled_size, seed=h.seed + 3,
                                               power=h.scramble_power, ramp=h.scramble_ramp))
            if h.stray_size:
                parts.append(self._soft_digits("train", tr, stray_digits, n=h.stray_size, seed=h.seed + 4,
                                               power=h.stray_power, max_strays=h.stray_max,
                                               min_dist=h.stray_min_dist, ramp=h.stray_ramp))
        self._tensors = {"train": _cat(parts), "val_tp": val_lab, "val_fp": self._random(h.val_random, h.seed + 2)}

    def train_dataloader(self):
        return _loader(self._tensors["train"], self.hparams.batch_size, True, self.hparams.num_workers,
                       self.shuffle_generator())

    def val_dataloader(self):
        h = self.hparams
        return [_loader(self._tensors[k], h.batch_size, False, h.num_workers) for k in ("val_tp", "val_fp")]


class ClipRendersDataModule(SeededShuffle, L.LightningDataModule):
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
        figure_augmentations: augmented copies per Tangram category (shared by its figures when
            the library has several for one category); ``max_shift`` (canvas units)
            and ``max_rotation`` (units of pi) bound the whole-figure translation and rotation
            (:func:`flatplay.figures.augment_figure`); ``max_shift=None`` places each copy anywhere in
            the canvas instead (:func:`flatplay.figures.place_figure`, uniform over the positions
            that keep it inside).
        mirror: also mirror half of the augmented figures (:func:`flatplay.figures.mirror_figure`).
        max_scale: zoom each augmented render by a factor from ``[1 - max_scale, 1 + max_scale]``
            about the figure's centre (in pixels: the pieces have one size in the env itself).
        piece_jitter, piece_jitter_rotation: move every piece of an augmented figure on its own by
            up to this much (canvas units, units of pi; :func:`flatplay.figures.jitter_pieces`).
        partial_size: figures with pieces missing, displaced or split off, made from the training
            split (``labelled="figures"``), each kind a third of them: ``k`` of 1..``partial_max_pieces``
            pieces are removed (not drawn), or moved to random free places
            (:func:`flatplay.figures.displace_pieces`: anywhere in the canvas or, half the time, near
            the figure, within ``partial_near`` canvas units of its bounding box; with k = 7 a compact
            heap of pieces that is no figure), or the figure is split into 2 or 3 random groups and
            every group but the largest (by area) is moved rigidly elsewhere
            (:func:`flatplay.figures.move_group`: the parts stay, the arrangement goes; ``k`` = the
            pieces moved); the target is ``w * onehot + (1 - w) * uniform`` with
            ``w = (1 - a) ** partial_power`` and ``a`` the share of the figure's area the ``k`` pieces
            cover. Trained like the random renders (cross-entropy to the target, no entropy term).
        nudge_size: figures on their way to being assembled, made from the training split
            (``labelled="figures"``): ``k`` of 1..7 pieces each nudged off its slot by a distance drawn
            log-uniformly from ``[nudge_min_shift, nudge_max_shift]`` canvas units and turned by up
            to ``nudge_max_turn`` (units of pi) times that distance over ``nudge_max_shift``, every
            state valid (:func:`flatplay.figures.nudge_pieces`); the target is
            ``w * onehot + (1 - w) * uniform`` with ``w = assembly_weight(errors, nudge_sigma) **
            nudge_power`` (:func:`flatplay.figures.assembly_weight`: the area share of the pieces
            near their slots, each weighted by ``exp(-(e / sigma)^2)`` of its corner error). Unlike
            the partial figures, whose pieces are either in place or gone, these give a slope: the
            nearer each piece to its slot, the surer the target.
        likeness_size: arrangements anywhere between a random arrangement and a figure, labelled by how
            far they have come towards the figure they are most like (``labelled="figures"``): a half
            are figures of the training split, turned by any angle up to ``likeness_rotation`` (units
            of pi), with 1..7 pieces nudged by distances drawn log-uniformly from ``[nudge_min_shift,
            likeness_max_shift]``; a quarter random arrangements of the reset distribution; a quarter
            those with 2..6 pieces heaped into one box. Each is labelled by
            :func:`flatplay.figures.figure_likeness` (poses only: every piece in turn fixes where the
            figure would lie, the others count by area with ``exp(-(e / likeness_sigma)^2)`` of
            their corner error): the target is ``w * onehot(best) + (1 - w) * uniform``, ``w =
            L_best ** nudge_power``. A slope from any arrangement towards the figures, anywhere on
            the canvas, under any rotation.
        heap_size: random arrangements of the reset distribution with 2 to 5 of their pieces heaped
            into one random box of side 0.15 to 0.3 (``labelled="figures"``): clusters of pieces
            that form no figure, with uniform targets like the random renders.
        background_size: renders of an (almost) empty canvas (0 to ``background_pieces`` pieces at
            random places), labelled with one extra background class, index ``len(categories)``:
            the model pairs it with its ``baseline_prompt`` (the text baseline ``l_b`` of (2.22),
            e.g. "A white canvas"). They are training data only (not in the held-out sets).
        creations_size: how many true creations ``labelled="creations"`` draws.
        crop: ``{"min_side": s, "margin": m}``: the model sees a square window around what is drawn
            (:func:`flatplay.scorers.preprocess.content_crop`: at least ``s`` of the render's side,
            ``m`` of the drawn extent as margin on each side) instead of the whole render, in
            training as at inference (stored in the checkpoint metadata); None: the whole render.
        negatives: ``.npz`` files of env states (``states [N, D]``, e.g. the reward model's false
            positives in free play: ``flatplay judge RUN_DIR... --false-positives FILE.npz``), each
            state rendered once and given a uniform target like the random renders: hard negatives
            that the planner found, not the reset distribution. ``negatives_target="likeness"``
            (``labelled="figures"``) labels them instead as the likeness data is labelled
            (:func:`flatplay.figures.figure_likeness`): the planner's own states, told how much of a
            figure they really are.

    With partial, nudged or likeness data (or likeness-labelled negatives) the training targets are
    probability rows ``[N, K]`` (one-hot for labelled images, uniform for random renders, the mix for
    the others), otherwise class
    indices (-1 for random renders); ``K = len(categories) + 1`` with a background class.
    """

    def __init__(self, labelled: str = "digits", categories: list[str] | None = None, env: str = "shapegrid",
                 env_params: dict[str, Any] | None = None, random_size: int = 1000, val_fraction: float = 0.2,
                 val_random: int = 200, image_size: int = 224, glyphs_per_class: int = 20,
                 figure_augmentations: int = 16, max_shift: float | None = 0.05, max_rotation: float = 0.1,
                 batch_size: int = 32, num_workers: int = 0, seed: int = 0, creations_size: int = 200,
                 mirror: bool = False, max_scale: float = 0.0, piece_jitter: float = 0.0,
                 piece_jitter_rotation: float = 0.0, partial_size: int = 0, partial_max_pieces: int = 3,
                 partial_power: float = 2.0, partial_near: float = 0.1, heap_size: int = 0, background_size: int = 0,
                 background_pieces: int = 2, negatives: list[str] | None = None,
                 crop: dict[str, float] | None = None, nudge_size: int = 0, nudge_min_shift: float = 0.005,
                 nudge_max_shift: float = 0.25, nudge_max_turn: float = 0.25, nudge_sigma: float = 0.03,
                 nudge_power: float = 1.0, likeness_size: int = 0, likeness_sigma: float = 0.08,
                 likeness_max_shift: float = 0.6, likeness_rotation: float = 1.0,
                 negatives_target: str = "uniform"):
        super().__init__()
        check(random_size >= 0, f"random_size must be >= 0, got {random_size}")
        check(max_shift is None or max_shift >= 0, f"max_shift must be >= 0 or None (anywhere), got {max_shift}")
        check(0 <= max_scale < 1, f"max_scale must lie in [0, 1), got {max_scale}")
        check(piece_jitter >= 0 and piece_jitter_rotation >= 0,
              f"piece_jitter and piece_jitter_rotation must be >= 0, got {piece_jitter}, {piece_jitter_rotation}")
        check(partial_size >= 0, f"partial_size must be >= 0, got {partial_size}")
        check(1 <= partial_max_pieces <= 7, f"partial_max_pieces must lie in 1..7, got {partial_max_pieces}")
        check(partial_near >= 0, f"partial_near must be >= 0, got {partial_near}")
        check(partial_power > 0, f"partial_power must be > 0, got {partial_power}")
        check(background_size >= 0, f"background_size must be >= 0, got {background_size}")
        check(0 <= background_pieces <= 7, f"background_pieces must lie in 0..7, got {background_pieces}")
        check(heap_size >= 0, f"heap_size must be >= 0, got {heap_size}")
        check(nudge_size >= 0, f"nudge_size must be >= 0, got {nudge_size}")
        check(0 < nudge_min_shift <= nudge_max_shift, "nudge_min_shift and nudge_max_shift must satisfy "
              f"0 < min <= max, got {nudge_min_shift}, {nudge_max_shift}")
        check(nudge_max_turn >= 0 and nudge_sigma > 0 and nudge_power > 0, "nudge_max_turn must be >= 0, "
              f"nudge_sigma and nudge_power > 0, got {nudge_max_turn}, {nudge_sigma}, {nudge_power}")
        check(negatives_target in ("uniform", "likeness"),
              f"negatives_target must be 'uniform' or 'likeness', got {negatives_target!r}")
        check(negatives_target == "uniform" or labelled == "figures",
              "negatives_target='likeness' needs labelled='figures' (Tangram figures)")
        check(likeness_size >= 0 and likeness_sigma > 0 and likeness_max_shift >= nudge_min_shift
              and likeness_rotation >= 0, "likeness_size must be >= 0, likeness_sigma > 0, likeness_max_shift >= "
              f"nudge_min_shift and likeness_rotation >= 0, got {likeness_size}, {likeness_sigma}, "
              f"{likeness_max_shift}, {likeness_rotation}")
        for name, value in (("partial_size", partial_size), ("nudge_size", nudge_size),
                            ("likeness_size", likeness_size), ("heap_size", heap_size),
                            ("background_size", background_size)):
            check(value == 0 or labelled == "figures", f"{name} needs labelled='figures' (Tangram figures)")
        check(val_random >= 1, f"val_random must be >= 1, got {val_random}")
        check(creations_size >= 1, f"creations_size must be >= 1, got {creations_size}")
        grid = labelled in ("digits", "glyphs") or labelled.startswith("mnist:")
        check(grid or labelled in ("figures", "creations", "none") or labelled.startswith("folder:"),
              f"labelled must be 'digits', 'mnist:PATH', 'glyphs', 'figures', 'creations', 'folder:PATH' or "
              f"'none', got {labelled!r}")
        self.crop = check_crop(crop, "data.crop")
        self.core = make_core(env, **(env_params or {}))
        self._negative_states = [read_negatives(path, self.core) for path in (negatives or [])]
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
            return figure_categories()
        if lab == "creations":
            return list(self.core.creation_categories())
        if lab.startswith("folder:"):
            return sorted(p.name for p in _folder(lab[7:]).iterdir() if p.is_dir())
        return source_categories(lab)

    @property
    def num_classes(self) -> int:
        return len(self.categories)

    @property
    def background(self) -> bool:
        """Whether the training data has the extra background class (index ``num_classes``)."""
        return self.hparams.background_size > 0

    def metadata(self) -> dict[str, Any]:
        render = None if self.hparams.labelled.startswith("folder:") else {
            "env": self.hparams.env, "params": self.core.params_dict()}
        meta = {"categories": list(self.categories), "render": render}
        if self.crop is not None:
            meta["crop"] = dict(self.crop)
        return meta

    def _resize(self, images: np.ndarray) -> np.ndarray:
        """Renders at the model's input size, resized exactly as the scorer resizes them at inference
        (:func:`flatplay.scorers.preprocess.to_clip_tensor` with an identity normalisation; first
        :func:`~flatplay.scorers.preprocess.content_crop` with ``crop``)."""
        s = self.hparams.image_size
        if self.crop is not None:
            return content_crop(images, s, **self.crop)
        if images.shape[1:3] == (s, s):
            return images
        if not len(images):
            return np.zeros((0, s, s, 3), np.uint8)
        pixels = to_clip_tensor(images, s, (0.0, 0.0, 0.0), (1.0 / 255.0,) * 3, "cpu")  # uint8 values as float
        return pixels.permute(0, 2, 3, 1).round().to(torch.uint8).numpy()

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
        states, labels, zoom = self._figure_states()
        return self._render_figures(states, zoom), labels

    def _figure_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The library figures and their augmented copies: ``(states [N, D], labels [N], zoom [N])``.
        A category's ``figure_augmentations`` copies are shared by its figures (each figure gets
        ``ceil(figure_augmentations / figures of its category)``), so the classes stay balanced."""
        h = self.hparams
        rng = np.random.default_rng(h.seed)
        states, labels, zoom = [], [], []
        for label, category in enumerate(self.categories):
            names = category_figures(category)
            for name in names:
                base = np.asarray(figure_state(name, self.core), dtype=np.float64)
                states.append(base)
                labels.append(label)
                zoom.append(1.0)
                self._augment(base, label, -(-h.figure_augmentations // len(names)), rng, states, labels, zoom)
        return np.stack(states), np.array(labels, dtype=np.int64), np.array(zoom)

    def _augment(self, base: np.ndarray, label: int, copies: int, rng: np.random.Generator, states: list,
                 labels: list, zoom: list) -> None:
        """Append ``copies`` augmented copies of the figure ``base`` (see the class docstring)."""
        h = self.hparams
        for _ in range(copies):
            if h.max_shift is None:
                state = place_figure(base, rng, h.max_rotation, mirror=h.mirror, margin=0.25 * h.max_scale)
            else:
                state = mirror_figure(base) if h.mirror and rng.random() < 0.5 else base
                state = augment_figure(state, rng, h.max_shift, h.max_rotation)
            if h.piece_jitter or h.piece_jitter_rotation:
                state = jitter_pieces(state, rng, h.piece_jitter, h.piece_jitter_rotation)
            states.append(state)
            labels.append(label)
            zoom.append(rng.uniform(1.0 - h.max_scale, 1.0 + h.max_scale) if h.max_scale else 1.0)

    def _render_figures(self, states: np.ndarray, zoom: np.ndarray, cores: dict | None = None,
                        keep: list | None = None) -> np.ndarray:
        """Renders of ``states`` zoomed by ``zoom`` about each figure's centre, at the input size;
        ``keep[i]`` (a tuple of piece indices, or None for all) draws only those pieces."""
        out = []
        for start in range(0, len(states), 512):
            chunk = slice(start, start + 512)
            images = self._draw(states[chunk], None if keep is None else keep[chunk], cores)
            out.append(self._resize(self._zoom(images, states[chunk], zoom[chunk])))
        return np.concatenate(out) if out else self._resize(np.zeros((0, *self.core.image_shape), np.uint8))

    def _draw(self, states: np.ndarray, keep: list | None, cores: dict | None) -> np.ndarray:
        """Renders ``[n, h, w, 3]``; pieces outside ``keep[i]`` are not drawn (a core with only those
        pieces in play; an empty tuple is the empty canvas)."""
        if keep is None:
            return self.core.render(states)
        images = np.empty((len(states), *self.core.image_shape), np.uint8)
        for i, (state, pieces) in enumerate(zip(states, keep)):
            images[i] = self._piece_core(pieces, cores).render(state) if pieces else self._blank()
        return images

    def _piece_core(self, pieces: tuple, cores: dict | None):
        if cores is None or pieces not in cores:
            core = make_core(self.hparams.env, **{**(self.hparams.env_params or {}), "pieces": list(pieces)})
            if cores is None:
                return core
            cores[pieces] = core
        return cores[pieces]

    def _blank(self) -> np.ndarray:
        """The empty canvas (white, or black with ``invert``)."""
        return np.full(self.core.image_shape, 0 if self.core.params_dict().get("invert") else 255, np.uint8)

    def _zoom(self, images: np.ndarray, states: np.ndarray, zoom: np.ndarray) -> np.ndarray:
        if not len(images) or np.all(zoom == 1.0):
            return images
        px = self.core.pixel_vertices(states).reshape(len(states), -1, 2)
        centre = (px.min(axis=1) + px.max(axis=1)) / 2.0
        out = images.copy()
        fill = tuple(int(v) for v in self._blank()[0, 0])
        for i in np.flatnonzero(zoom != 1.0):
            s, (cx, cy) = zoom[i], centre[i]
            m = np.array([[s, 0.0, (1.0 - s) * cx], [0.0, s, (1.0 - s) * cy]])
            out[i] = cv2.warpAffine(images[i], m, images.shape[2:0:-1], flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=fill)
        return out

    def _partial(self, states: np.ndarray, labels: np.ndarray, zoom: np.ndarray, n: int, seed: int,
                 width: int) -> list[torch.Tensor]:
        """``[x, soft target [n, width], labelled False]``: figures of ``states`` with pieces missing,
        displaced or split off (see the class docstring)."""
        h = self.hparams
        rng = np.random.default_rng(seed)
        area = piece_area_fractions()
        pick = rng.integers(0, len(states), n)
        out, keep, targets = states[pick].copy(), [], np.full((n, width), 0.0, np.float32)
        cores: dict = {}
        for i, j in enumerate(pick):
            k = int(rng.integers(1, h.partial_max_pieces + 1))
            pieces = rng.choice(7, size=k, replace=False)
            kind = rng.integers(3)
            if kind == 2:  # split into groups; all but the largest move (k is then the moved pieces)
                group = rng.integers(int(rng.integers(2, 4)), size=7)
                kept = max(set(group.tolist()), key=lambda g: area[group == g].sum())
                pieces = np.flatnonzero(group != kept)
                for g in set(group.tolist()) - {kept}:
                    out[i] = move_group(out[i], rng, np.flatnonzero(group == g))
                keep.append(None)
            elif kind == 0 and k < 7:
                keep.append(tuple(int(p) for p in np.setdiff1d(np.arange(7), pieces)))
            else:
                box = None
                if rng.random() < 0.5:
                    low, high = figure_bounds(out[i])
                    box = (*(low - h.partial_near), *(high + h.partial_near))
                out[i] = displace_pieces(out[i], rng, pieces, box)
                keep.append(None)
            w = (1.0 - float(area[pieces].sum())) ** h.partial_power
            targets[i] = (1.0 - w) / width
            targets[i, labels[j]] += w
        whole = [p is None for p in keep]
        images = np.empty((n, h.image_size, h.image_size, 3), np.uint8)
        if any(whole):
            images[whole] = self._render_figures(out[whole], zoom[pick][whole])
        parts = [i for i, p in enumerate(keep) if p is not None]
        if parts:
            images[parts] = self._render_figures(out[parts], zoom[pick][parts], cores, [keep[i] for i in parts])
        return [torch.from_numpy(images), torch.from_numpy(targets), torch.zeros(n, dtype=torch.bool)]

    def _nudged(self, states: np.ndarray, labels: np.ndarray, zoom: np.ndarray, n: int, seed: int,
                width: int) -> list[torch.Tensor]:
        """``[x, soft target [n, width], labelled False]``: figures of ``states`` with pieces nudged
        off their slots and graded targets (see the class docstring)."""
        h = self.hparams
        pick, out, errors = nudged_figures(states, np.random.default_rng(seed), n, h.nudge_min_shift,
                                           h.nudge_max_shift, h.nudge_max_turn)
        w = (assembly_weight(errors, h.nudge_sigma) ** h.nudge_power).astype(np.float32)
        targets = np.repeat(((1.0 - w) / width)[:, None], width, axis=1)
        targets[np.arange(n), labels[pick]] += w
        images = self._render_figures(out, zoom[pick])
        return [torch.from_numpy(images), torch.from_numpy(targets), torch.zeros(n, dtype=torch.bool)]

    def _heap_states(self, rng: np.random.Generator, n: int, sides=(0.15, 0.3), counts=(2, 6),
                     legal_only: bool = False) -> np.ndarray:
        """Random arrangements with ``counts[0]..counts[1] - 1`` pieces heaped into one random box.
        ``legal_only``: every state legal (a heap whose pieces could not all be placed without overlap
        is drawn again, up to 20 times, then left as the random arrangement it started from);
        otherwise a piece that found no free place may overlap (``displace_pieces``' fallback)."""
        states = self.core.reset(rng, n)
        for i in range(n):
            for _ in range(20 if legal_only else 1):
                side = rng.uniform(*sides)
                x0, y0 = rng.uniform(0.0, 1.0 - side, size=2)
                pieces = rng.choice(7, size=int(rng.integers(*counts)), replace=False)
                heap = displace_pieces(states[i], rng, pieces, (x0, y0, x0 + side, y0 + side))
                if not legal_only or legal(heap[None])[0]:
                    states[i] = heap
                    break
        return states

    def _heaps(self, n: int, seed: int) -> list[torch.Tensor]:
        """``[x, target -1, labelled False]``: random arrangements with a few pieces heaped together."""
        states = self._heap_states(np.random.default_rng(seed), n)
        return _batch(torch.from_numpy(self._render_figures(states, np.ones(n))), None)

    def likeness_targets(self, states: np.ndarray) -> np.ndarray:
        """``[n, C]``: ``w * onehot(best) + (1 - w) * uniform`` over the figure classes, ``w = L_best **
        nudge_power`` with ``L = category_likeness(states, likeness_sigma)`` (a category: its best figure)."""
        h = self.hparams
        likeness = category_likeness(states, h.likeness_sigma, self.categories)
        w = likeness.max(1) ** h.nudge_power
        targets = np.repeat(((1.0 - w) / len(self.categories))[:, None], len(self.categories), axis=1)
        targets[np.arange(len(states)), likeness.argmax(1)] += w
        return targets

    def likeness_states(self, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """``(states [n, D], targets [n, C])`` of the likeness data (see the class docstring; the
        C figure classes, without the background class)."""
        h = self.hparams
        rng = np.random.default_rng(seed)
        n_fig, n_rand = n // 2, n // 4
        bases = np.stack([place_figure(figure_state(names[k % len(names)], self.core), rng, h.likeness_rotation)
                          for names in map(category_figures, self.categories) for k in range(8)])
        _, figs, _ = nudged_figures(bases, rng, n_fig, h.nudge_min_shift, h.likeness_max_shift, h.nudge_max_turn)
        states = np.concatenate([figs, self.core.reset(rng, n_rand),
                                 self._heap_states(rng, n - n_fig - n_rand, (0.15, 0.35), (2, 7), legal_only=True)])
        return states, self.likeness_targets(states)

    def _likeness(self, states: np.ndarray, targets: np.ndarray, width: int) -> list[torch.Tensor]:
        """``[x, soft target [n, width], labelled False]``: ``states`` rendered, with their likeness
        ``targets`` ``[n, C]`` (zero for a background class)."""
        n = len(states)
        soft = np.zeros((n, width), np.float32)
        soft[:, :targets.shape[1]] = targets
        images = self._render_figures(states, np.ones(n))
        return [torch.from_numpy(images), torch.from_numpy(soft), torch.zeros(n, dtype=torch.bool)]

    def _background(self, n: int, seed: int) -> list[torch.Tensor]:
        """``[x, target = num_classes, labelled True]``: (almost) empty canvases, 0 to
        ``background_pieces`` pieces of a random arrangement of the reset distribution."""
        h = self.hparams
        rng = np.random.default_rng(seed)
        states = self.core.reset(rng, n)
        active = np.flatnonzero(self.core.active)  # Tangram's pieces in play (labelled="figures")
        keep = []
        for _ in range(n):
            m = int(rng.integers(0, min(h.background_pieces, len(active)) + 1))
            keep.append(tuple(sorted(int(p) for p in rng.choice(active, size=m, replace=False))))
        images = self._render_figures(states, np.ones(n), {}, keep)
        return [torch.from_numpy(images), torch.full((n,), self.num_classes, dtype=torch.long),
                torch.ones(n, dtype=torch.bool)]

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

    def _negatives(self) -> list[torch.Tensor]:
        states = np.concatenate(self._negative_states)
        images = [self._resize(im) for im in render_in_chunks(self.core, states)]
        return _batch(torch.from_numpy(np.concatenate(images)), None)

    def _random(self, n: int, seed: int) -> list[torch.Tensor]:
        states = self.core.reset(np.random.default_rng(seed), n)
        images = [self._resize(im) for im in render_in_chunks(self.core, states)] if n else [self._resize(
            np.zeros((0, *self.core.image_shape), np.uint8))]
        return _batch(torch.from_numpy(np.concatenate(images)), None)

    def setup(self, stage: str | None = None) -> None:
        if self._tensors:
            return
        h = self.hparams
        if h.labelled == "figures":
            states, labels, zoom = self._figure_states()
            images = self._render_figures(states, zoom)
        else:
            images, labels = self._labelled_images()
        parts_train, val_tp = [], None
        if len(images) >= 2:
            tr, va = split_indices(len(images), h.val_fraction, h.seed)
            parts_train.append(_batch(torch.from_numpy(images[tr]), labels[tr]))
            val_tp = _batch(torch.from_numpy(images[va]), labels[va])
        if h.random_size:
            parts_train.append(self._random(h.random_size, h.seed + 1))
        if h.background_size:
            parts_train.append(self._background(h.background_size, h.seed + 4))
        if h.heap_size:
            parts_train.append(self._heaps(h.heap_size, h.seed + 5))
        if self._negative_states and h.negatives_target == "uniform":
            parts_train.append(self._negatives())
        check(parts_train, "ClipRendersDataModule: no training data (labelled='none' and random_size=0)")
        if h.partial_size or h.nudge_size or h.likeness_size or h.negatives_target == "likeness":
            width = self.num_classes + int(self.background)
            parts_train = [_soft(p, width) for p in parts_train]
            if h.partial_size:
                parts_train.append(self._partial(states[tr], labels[tr], zoom[tr], h.partial_size, h.seed + 3, width))
            if h.nudge_size:
                parts_train.append(self._nudged(states[tr], labels[tr], zoom[tr], h.nudge_size, h.seed + 6, width))
            if h.likeness_size:
                parts_train.append(self._likeness(*self.likeness_states(h.likeness_size, h.seed + 7), width))
            if self._negative_states and h.negatives_target == "likeness":
                mined = np.concatenate(self._negative_states)
                parts_train.append(self._likeness(mined, self.likeness_targets(mined), width))
        self._tensors = {"train": _cat(parts_train), "val_fp": self._random(h.val_random, h.seed + 2)}
        if val_tp is not None:
            self._tensors["val_tp"] = val_tp

    def train_dataloader(self):
        h = self.hparams
        return _loader(self._tensors["train"], h.batch_size, True, h.num_workers, self.shuffle_generator())

    def val_dataloader(self):
        h = self.hparams
        keys = [k for k in ("val_tp", "val_fp") if k in self._tensors]
        return [_loader(self._tensors[k], h.batch_size, False, h.num_workers) for k in keys]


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
