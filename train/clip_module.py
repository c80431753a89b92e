"""ClipFinetuneModule: CLIP fine-tuned with entropy regularization and uniform-labelled random renders.

The thesis proposes this (Section 3.4.7, (3.2)) and leaves it as future work (Chapter 5). The loss
on a batch of renders: cross-entropy over the category prompts on labelled renders
+ kappa * mean(sum p log p) on labelled renders (3.2) + cross-entropy to uniform on random renders,
with ``p = softmax(logit_scale * cos(image, prompt))`` (tau = 1 / logit_scale, 0.01 for CLIP).
The prompt of category c is ``prefix + c + suffix``.

The open_clip model is ``self.net``; ``freeze_text`` keeps the text tower fixed (its prompt
embeddings are then computed once), ``train_last_k`` trains only the last k vision blocks (plus
the final norm and projection). Precision (``bf16-mixed``, ``16-mixed``) and DDP come from the
Trainer. Checkpoints carry ``checkpoint["flatplay"]`` (kind "openclip", written by
``flatplay.scorers.checkpoint.scorer_metadata``), loadable by ``load_scorer``.
"""

from __future__ import annotations

from typing import Any

import lightning as L
import torch
import torch.nn.functional as F

from flatplay.errors import ConfigError, check
from flatplay.scorers import load_scorer
from flatplay.scorers.checkpoint import scorer_metadata
from flatplay.scorers.preprocess import to_clip_tensor
from train.flatnet_module import train_config, training_context
from train.losses import regularized_loss
from train.metrics import VAL_SETS, validation_metrics


class ClipFinetuneModule(L.LightningModule):
    """Args:
        model: any open_clip spec ``load_scorer`` accepts: ``openclip:MODEL:PRETRAINED`` (a tag or a
            local weights file) or ``openclip:local-dir:PATH``.
        categories: category names; default: the DataModule's.
        prefix, suffix: prompt template around each category (Section 3.4.3).
        kappa: entropy-regularization strength of (3.2).
        random_weight: weight of the uniform-target cross-entropy on random renders.
        freeze_text: keep the text tower fixed.
        train_last_k: train only the last k vision blocks (None = the whole vision tower).
        lr, weight_decay: AdamW.
    """

    def __init__(self, model: str = "openclip:ViT-B-32:openai", categories: list[str] | None = None,
                 prefix: str = "", suffix: str = "", kappa: float = 0.5, random_weight: float = 1.0,
                 freeze_text: bool = True, train_last_k: int | None = None, lr: float = 1e-5,
                 weight_decay: float = 0.0):
        super().__init__()
        check(kappa >= 0, f"kappa must be >= 0, got {kappa}")
        check(train_last_k is None or train_last_k >= 0, f"train_last_k must be >= 0, got {train_last_k}")
        self.save_hyperparameters()
        check(model.startswith("openclip:"), f"model must be an openclip:... spec, got {model!r}")
        scorer = load_scorer(model)  # the same factory as inference: weights, config, preprocessing
        self.net = scorer.model.train()
        self.tokenizer = scorer.tokenizer
        arch = scorer.meta["architecture"]
        self.model_name, self.model_cfg = arch["model_name"], arch["model_cfg"]
        self.clip_mean, self.clip_std = list(scorer.mean), list(scorer.std)
        self.image_size = int(scorer.input_size[0])
        self.categories: list[str] | None = list(categories) if categories else None
        self.render: dict[str, Any] | None = None
        self.training_context: dict[str, Any] = {}  # data and trainer settings, recorded in setup
        self._text_cache: torch.Tensor | None = None
        self._freeze()

    # --- which parameters train -----------------------------------------------------------------
    def _freeze(self) -> None:
        h = self.hparams
        self.net.logit_scale.requires_grad_(False)
        if h.freeze_text:
            for name, p in self.net.named_parameters():
                if not name.startswith("visual."):
                    p.requires_grad_(False)
        if h.train_last_k is not None:
            visual = self.net.visual
            blocks = _vision_blocks(visual)
            check(h.train_last_k <= len(blocks),
                  f"train_last_k must be <= the {len(blocks)} vision blocks of {self.model_name}, got {h.train_last_k}")
            visual.requires_grad_(False)
            for block in blocks[len(blocks) - h.train_last_k:] if h.train_last_k else []:
                block.requires_grad_(True)
            for name in ("ln_post", "proj", "attnpool", "head"):
                part = getattr(visual, name, None)
                if isinstance(part, torch.nn.Module):
                    part.requires_grad_(True)
                elif isinstance(part, torch.nn.Parameter):
                    part.requires_grad_(True)

    def setup(self, stage: str) -> None:
        dm = self.trainer.datamodule  # setup runs inside a Trainer; datamodule is None without one
        self.training_context = training_context(self.trainer)
        if dm is not None:
            if self.categories is None:
                self.categories = list(dm.categories)
            elif list(dm.categories) != self.categories:
                raise ConfigError(f"model.categories {self.categories} differ from the data's {list(dm.categories)}")
            check(dm.hparams.image_size == self.image_size,
                  f"data.image_size must be the model's input size {self.image_size}, got {dm.hparams.image_size}")
            self.render = dm.metadata().get("render")
        check(self.categories is not None, "model.categories must be given when training without a DataModule")

    # --- scoring ---------------------------------------------------------------------------------
    def prompts(self) -> list[str]:
        return [f"{self.hparams.prefix}{c}{self.hparams.suffix}" for c in self.categories]

    def text_embeddings(self) -> torch.Tensor:
        if self.hparams.freeze_text and self._text_cache is not None and self._text_cache.device == self.device:
            return self._text_cache
        tokens = self.tokenizer(self.prompts()).to(self.device)
        with torch.set_grad_enabled(not self.hparams.freeze_text and torch.is_grad_enabled()):
            emb = F.normalize(self.net.encode_text(tokens).float(), dim=-1)
        if self.hparams.freeze_text and not torch.is_inference_mode_enabled():
            self._text_cache = emb.detach()  # (inference tensors from validation cannot enter autograd)
        return emb

    def to_input(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 ``[N, h, w, 3]`` -> the model's normalised input (the scorer's own preprocessing)."""
        return to_clip_tensor(images, self.image_size, self.clip_mean, self.clip_std, self.device)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Logits ``[N, C]`` over the category prompts."""
        img = F.normalize(self.net.encode_image(self.to_input(images)).float(), dim=-1)
        return self.net.logit_scale.exp().float() * img @ self.text_embeddings().T

    def training_step(self, batch, batch_idx):
        images, target, labelled = batch
        parts = regularized_loss(self(images), target, labelled, self.hparams.kappa, self.hparams.random_weight)
        self.log_dict({f"train/{k}": v for k, v in parts.items()}, batch_size=len(images))
        self.log("train_loss", parts["loss"], prog_bar=True, batch_size=len(images))
        return parts["loss"]

    def validation_step(self, batch, batch_idx, dataloader_idx: int = 0):
        images, target, labelled = batch
        # which held-out set this is, from the batch itself (the data may have no labelled images, so
        # the loader index alone does not say): labelled images are true positives, random renders
        # false positives
        idx = VAL_SETS.index("tp" if bool(labelled.all()) else "fp")
        self.log_dict(validation_metrics(self(images), target, idx), prog_bar=True, add_dataloader_idx=False,
                      batch_size=len(images))

    def configure_optimizers(self):
        params = [p for p in self.parameters() if p.requires_grad]
        check(params, "ClipFinetuneModule: nothing to train (freeze_text with train_last_k=0)")
        return torch.optim.AdamW(params, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    # --- checkpoint ------------------------------------------------------------------------------
    def scorer_metadata(self) -> dict[str, Any]:
        """The checkpoint metadata (``flatplay.scorers.checkpoint.scorer_metadata``, kind "openclip")."""
        return scorer_metadata(
            "openclip", {"model_name": self.model_name, "model_cfg": self.model_cfg}, list(self.categories or []),
            prompts={"prefix": self.hparams.prefix, "suffix": self.hparams.suffix}, render=self.render,
            normalization={"mean": self.clip_mean, "std": self.clip_std}, train_config=train_config(self))

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["flatplay"] = self.scorer_metadata()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        meta = checkpoint.get("flatplay") or {}
        if meta.get("categories"):
            self.categories = list(meta["categories"])
        self.render = meta.get("render")


def _vision_blocks(visual: torch.nn.Module) -> list[torch.nn.Module]:
    """The residual blocks of an open_clip vision tower (ViT resblocks or ResNet stages)."""
    transformer = getattr(visual, "transformer", None)
    if transformer is not None and hasattr(transformer, "resblocks"):
        return list(transformer.resblocks)
    stages = [getattr(visual, f"layer{i}") for i in range(1, 5) if hasattr(visual, f"layer{i}")]
    if stages:
        return stages
    raise ConfigError(f"train_last_k: cannot find the blocks of vision tower {type(visual).__name__}")
