"""FlatnetModule: an entropy-regularized digit classifier on the ShapeGridWorld grid (Appendix E).

Loss (3.2): cross-entropy + kappa * mean(sum p log p) on labelled images (kappa is the lambda of
Table E.1) + cross-entropy to the uniform target on random arrangements. Adam, lr 1e-3, batch 128
(Appendix E). Every validation epoch logs accuracy and mean normalised entropy on held-out digits
(true positives) and mean normalised entropy on held-out random arrangements (false positives).

The network is ``self.net`` (``flatplay.scorers.flatnet.build_flatnet``), so a checkpoint's
``state_dict`` keys start with ``net.``; ``on_save_checkpoint`` adds ``checkpoint["flatplay"]``,
the metadata written by ``flatplay.scorers.checkpoint.scorer_metadata`` (the function whose output
``load_scorer`` reads), so every ``.ckpt`` loads through ``flatplay.scorers.load_scorer``.
"""

from __future__ import annotations

import json
from typing import Any

import lightning as L
import torch

from flatplay.errors import check
from flatplay.scorers.checkpoint import scorer_metadata
from flatplay.scorers.flatnet import ARCHS, FlatnetEnsemble, build_flatnet
from train.checkpoint_io import check_resume_fits
from train.losses import regularized_loss
from train.metrics import validation_metrics


class FlatnetModule(L.LightningModule):
    """Args:
        arch: "compact" (default, small), "compact-half" (half its channels), "compact-framed"
            (compact behind MNIST's normalisation of the input), "flatnetlite" or "flatnet"
            (REFERENCE "Flatnet", Table E.1); :data:`flatplay.scorers.flatnet.ARCHS`.
        kappa: entropy-regularization strength (lambda in Table E.1; kappa in (3.2)).
        random_weight: weight of the uniform-target cross-entropy on random images.
        lr: Adam learning rate (1e-3, Appendix E).
        num_classes: taken from the DataModule when left None.
        input_size: side of the network input; must equal the DataModule's ``input_size``.
        members: 1 (default) trains one network; K > 1 an ensemble of K
            (``flatplay.scorers.flatnet.FlatnetEnsemble``): K networks from different initial
            weights on the same batches, each with the loss (3.2) of its own logits (the loss is the
            mean over members); validation and the exported scorer use their mean probabilities.
    """

    def __init__(self, arch: str = "compact", kappa: float = 0.0, random_weight: float = 1.0, lr: float = 1e-3,
                 num_classes: int | None = None, input_size: int = 28, members: int = 1):
        super().__init__()
        check(arch in ARCHS, f"arch must be one of {list(ARCHS)}, got {arch!r}")
        check(kappa >= 0, f"kappa must be >= 0, got {kappa}")
        check(lr > 0, f"lr must be > 0, got {lr}")
        check(isinstance(members, int) and not isinstance(members, bool) and members >= 1,
              f"members must be an integer >= 1, got {members!r}")
        self.save_hyperparameters()
        self.net: torch.nn.Module | None = None
        self.data_meta: dict[str, Any] = {}
        self.training_context: dict[str, Any] = {}  # data and trainer settings, recorded in setup
        if num_classes is not None:
            self._build(num_classes, input_size)

    def _build(self, num_classes: int, input_size: int) -> None:
        self.hparams.num_classes = int(num_classes)
        self.net = build_flatnet(self.hparams.arch, int(num_classes), int(input_size), int(self.hparams.members))

    def setup(self, stage: str) -> None:
        dm = self.trainer.datamodule  # setup runs inside a Trainer; datamodule is None without one
        self.training_context = training_context(self.trainer)
        if dm is None:
            check(self.net is not None, "FlatnetModule: num_classes must be given when training without a DataModule")
            return
        size = int(getattr(dm.hparams, "input_size", self.hparams.input_size))
        check(size == self.hparams.input_size,
              f"model.input_size ({self.hparams.input_size}) must equal data.input_size ({size})")
        if self.net is None:
            self._build(dm.num_classes, size)
        check(self.hparams.num_classes == dm.num_classes,
              f"model.num_classes ({self.hparams.num_classes}) must equal the data's {dm.num_classes} categories")
        self.data_meta = dm.metadata()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def training_step(self, batch, batch_idx):
        x, target, labelled = batch
        if isinstance(self.net, FlatnetEnsemble):  # every member its own loss (3.2); their mean
            each = [regularized_loss(z, target, labelled, self.hparams.kappa, self.hparams.random_weight)
                    for z in self.net.member_logits(x)]
            parts = {k: torch.stack([p[k] for p in each]).mean() for k in each[0]}
        else:
            parts = regularized_loss(self(x), target, labelled, self.hparams.kappa, self.hparams.random_weight)
        self.log_dict({f"train/{k}": v for k, v in parts.items()}, prog_bar=False, batch_size=len(x))
        self.log("train_loss", parts["loss"], prog_bar=True, batch_size=len(x))
        return parts["loss"]

    def validation_step(self, batch, batch_idx, dataloader_idx: int = 0):
        x, target, _ = batch
        metrics = validation_metrics(self(x), target, dataloader_idx)
        # sync_dist: under DDP every rank logs (and checkpoints on) the mean over all ranks' batches
        self.log_dict(metrics, prog_bar=True, add_dataloader_idx=False, batch_size=len(x), sync_dist=True)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)

    def scorer_metadata(self) -> dict[str, Any]:
        """The checkpoint metadata (``flatplay.scorers.checkpoint.scorer_metadata``, kind "flatnet")."""
        meta = self.data_meta
        return scorer_metadata(
            "flatnet", {"arch": self.hparams.arch, "input_size": int(self.hparams.input_size),
                        "num_classes": int(self.hparams.num_classes),
                        **({"members": int(self.hparams.members)} if self.hparams.members > 1 else {})},
            meta.get("categories", [str(i) for i in range(self.hparams.num_classes)]),
            render=meta.get("render"), normalization=meta.get("normalization", {"mean": [0.5], "std": [0.5]}),
            train_config=_without_later_defaults(train_config(self)))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["flatplay"] = self.scorer_metadata()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        meta = checkpoint.get("flatplay") or {}
        arch = meta.get("architecture", {})
        if self.net is None and arch:
            self.hparams.members = int(arch.get("members", 1))
            self._build(arch["num_classes"], arch["input_size"])
        check_resume_fits(self, checkpoint)
        self.data_meta = {k: meta[k] for k in ("categories", "render", "normalization") if k in meta}


def training_context(trainer: L.Trainer) -> dict[str, Any]:
    """Plain-data record of the data module and trainer settings a module is trained with."""
    dm = trainer.datamodule
    context = {"data": {"class": type(dm).__name__, **_plain(dm.hparams)}} if dm is not None else {}
    context["trainer"] = {"max_epochs": trainer.max_epochs, "precision": str(trainer.precision)}
    return context


#: Init arguments added after a shipped flatnet was trained, with their defaults: a checkpoint's
#: train config leaves them out while they have that value, so the metadata of a model trained without
#: them stays what it was, and the shipped builtin:digits rebuilds byte for byte.
LATER_DEFAULTS = {"model": {"members": 1},
                  "data": {"negatives": None, "stray_size": 0, "stray_max": 3, "stray_power": 12.0,
                           "stray_min_dist": 4.0, "negatives_target": "uniform",
                           "scramble_ramp": None, "stray_ramp": None}}


def _without_later_defaults(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` without the :data:`LATER_DEFAULTS` entries that hold their default."""
    for part, defaults in LATER_DEFAULTS.items():
        if part in config:
            config[part] = {k: v for k, v in config[part].items() if k not in defaults or v != defaults[k]}
    return config


def train_config(module: L.LightningModule) -> dict[str, Any]:
    """Plain-data record of how the model was trained: the model's hyperparameters and the
    ``training_context`` its ``setup`` recorded (empty when it never ran inside a Trainer)."""
    return {"model": {"class": type(module).__name__, **_plain(module.hparams)}, **module.training_context}


def _plain(d) -> dict[str, Any]:
    return json.loads(json.dumps(dict(d), default=str))
