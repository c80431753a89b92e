"""ClipFinetuneModule: CLIP fine-tuned with entropy regularization and uniform-labelled random renders.

The thesis proposes this (Section 3.4.7, (3.2)) and leaves it as future work (Chapter 5). The loss
on a batch of renders: cross-entropy over the category prompts on labelled renders
+ kappa * mean(sum p log p) on labelled renders (3.2) + cross-entropy to uniform on random renders,
with ``p = softmax(logit_scale * cos(image, prompt))`` (tau = 1 / logit_scale, 0.01 for CLIP).
The prompt of category c is ``prefix + c + suffix``.

The open_clip model is ``self.net``: loaded from a scorer spec (``model``: open_clip weights, or a
flatplay CLIP checkpoint/export to fine-tune further, e.g. ``builtin:tangram-base``) or, with
``model_cfg``, a randomly initialised open_clip architecture (pretrained=None; e.g. the small
CLIP of ``builtin:tangram``). ``freeze_text`` keeps the text tower fixed (its prompt
embeddings are then computed once), ``train_last_k`` trains only the last k vision blocks (plus
the final norm and projection). ``baseline_prompt`` adds one more prompt to the training softmax,
the class of the DataModule's background renders (``background_size``; e.g. "A white canvas", the
text baseline ``l_b`` of (2.22)); scoring and validation use the categories alone.
``prompt_templates`` trains the text tower on further ``(prefix, suffix)`` pairs, one per step in
turn after the model's own, so other prompt templates mean something to it too. Precision
(``bf16-mixed``, ``16-mixed``) and DDP come from the
Trainer. Checkpoints carry ``checkpoint["flatplay"]`` (kind "openclip", written by
``flatplay.scorers.checkpoint.scorer_metadata``), loadable by ``load_scorer``.
"""

from __future__ import annotations

import json
import logging
import tempfile
from pathlib import Path
from typing import Any

import lightning as L
import open_clip
import torch
import torch.nn.functional as F

from flatplay.errors import ConfigError, check
from flatplay.scorers import load_scorer
from flatplay.scorers.checkpoint import scorer_metadata
from flatplay.scorers.openclip import OpenClipScorer
from flatplay.scorers.preprocess import to_clip_tensor
from train.checkpoint_io import check_resume_fits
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
        model_cfg: an open_clip model config (``embed_dim``, ``vision_cfg``, ``text_cfg``, ...): build
            that architecture with random weights instead of loading ``model``, which then only
            names it (the metadata's ``model_name``).
        baseline_prompt: the extra training prompt of the background class (see above).
        prompt_templates: further ``[prefix, suffix]`` pairs trained in turn (needs a trainable text
            tower).
    """

    def __init__(self, model: str = "openclip:ViT-B-32:openai", categories: list[str] | None = None,
                 prefix: str = "", suffix: str = "", kappa: float = 0.5, random_weight: float = 1.0,
                 freeze_text: bool = True, train_last_k: int | None = None, lr: float = 1e-5,
                 weight_decay: float = 0.0, model_cfg: dict[str, Any] | None = None,
                 baseline_prompt: str | None = None, prompt_templates: list[list[str]] | None = None):
        super().__init__()
        check(kappa >= 0, f"kappa must be >= 0, got {kappa}")
        check(train_last_k is None or train_last_k >= 0, f"train_last_k must be >= 0, got {train_last_k}")
        templates = [tuple(t) for t in prompt_templates or []]
        check(all(len(t) == 2 and all(isinstance(x, str) for x in t) for t in templates),
              f"prompt_templates must be [prefix, suffix] pairs of strings, got {prompt_templates!r}")
        check(not templates or not freeze_text, "prompt_templates need a trainable text tower (freeze_text: false)")
        self.save_hyperparameters()
        if model_cfg is not None:
            scorer = random_openclip(model, model_cfg)
        else:
            scorer = load_scorer(model)  # the same factory as inference: weights, config, preprocessing
        check(isinstance(scorer, OpenClipScorer), f"model must be an open_clip scorer spec (openclip:..., or a "
                                                  f"flatplay CLIP checkpoint or export), got {model!r}")
        self.templates = [(prefix, suffix), *templates]
        self.net = scorer.model.train()
        self.tokenizer = scorer.tokenizer
        arch = scorer.meta["architecture"]
        self.model_name, self.model_cfg = arch["model_name"], arch["model_cfg"]
        self.clip_mean, self.clip_std = list(scorer.mean), list(scorer.std)
        self.image_size = int(scorer.input_size[0])
        self.categories: list[str] | None = list(categories) if categories else None
        self.render: dict[str, Any] | None = None
        self.crop: dict[str, float] | None = None  # the data's content crop (metadata "crop")
        self.training_context: dict[str, Any] = {}  # data and trainer settings, recorded in setup
        self._text_cache: dict[tuple[str, ...], torch.Tensor] = {}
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
            self.crop = dm.metadata().get("crop")
            check(not getattr(dm, "background", False) or self.hparams.baseline_prompt,
                  "data.background_size > 0 needs model.baseline_prompt (the text its background renders are paired with)")
        check(self.categories is not None, "model.categories must be given when training without a DataModule")

    # --- scoring ---------------------------------------------------------------------------------
    def prompts(self, template: int = 0) -> list[str]:
        prefix, suffix = self.templates[template]
        return [f"{prefix}{c}{suffix}" for c in self.categories]

    def training_prompts(self, step: int) -> list[str]:
        """The prompts of training step ``step``: the categories in template ``step mod T``, then the
        baseline prompt when there is one."""
        extra = [self.hparams.baseline_prompt] if self.hparams.baseline_prompt else []
        return self.prompts(step % len(self.templates)) + extra

    def text_embeddings(self, prompts: list[str] | None = None) -> torch.Tensor:
        prompts = self.prompts() if prompts is None else prompts
        cached = self._text_cache.get(tuple(prompts)) if self.hparams.freeze_text else None
        if cached is not None and cached.device == self.device:
            return cached
        tokens = self.tokenizer(prompts).to(self.device)
        with torch.set_grad_enabled(not self.hparams.freeze_text and torch.is_grad_enabled()):
            emb = F.normalize(self.net.encode_text(tokens).float(), dim=-1)
        if self.hparams.freeze_text and not torch.is_inference_mode_enabled():
            self._text_cache[tuple(prompts)] = emb.detach()  # (inference tensors from validation cannot enter autograd)
        return emb

    def to_input(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 ``[N, h, w, 3]`` -> the model's normalised input (the scorer's own preprocessing)."""
        return to_clip_tensor(images, self.image_size, self.clip_mean, self.clip_std, self.device)

    def forward(self, images: torch.Tensor, prompts: list[str] | None = None) -> torch.Tensor:
        """Logits ``[N, C]`` over the category prompts (or over ``prompts``)."""
        img = F.normalize(self.net.encode_image(self.to_input(images)).float(), dim=-1)
        return self.net.logit_scale.exp().float() * img @ self.text_embeddings(prompts).T

    def training_step(self, batch, batch_idx):
        images, target, labelled = batch
        logits = self(images, self.training_prompts(self.global_step))
        parts = regularized_loss(logits, target, labelled, self.hparams.kappa, self.hparams.random_weight)
        self.log_dict({f"train/{k}": v for k, v in parts.items()}, batch_size=len(images))
        self.log("train_loss", parts["loss"], prog_bar=True, batch_size=len(images))
        return parts["loss"]

    def validation_step(self, batch, batch_idx, dataloader_idx: int = 0):
        images, target, labelled = batch
        # which held-out set this is, from the batch itself (the data may have no labelled images, so
        # the loader index alone does not say): labelled images are true positives, random renders
        # false positives
        idx = VAL_SETS.index("tp" if bool(labelled.all()) else "fp")
        # sync_dist: under DDP every rank logs (and checkpoints on) the mean over all ranks' batches
        self.log_dict(validation_metrics(self(images), target, idx), prog_bar=True, add_dataloader_idx=False,
                      batch_size=len(images), sync_dist=True)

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
            normalization={"mean": self.clip_mean, "std": self.clip_std}, train_config=train_config(self),
            crop=self.crop)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["flatplay"] = self.scorer_metadata()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        check_resume_fits(self, checkpoint)  # one line instead of load_state_dict's multi-line error
        meta = checkpoint.get("flatplay") or {}
        if meta.get("categories"):
            self.categories = list(meta["categories"])
        self.render = meta.get("render")
        self.crop = meta.get("crop")


def _vision_blocks(visual: torch.nn.Module) -> list[torch.nn.Module]:
    """The residual blocks of an open_clip vision tower (ViT resblocks or ResNet stages)."""
    transformer = getattr(visual, "transformer", None)
    if transformer is not None and hasattr(transformer, "resblocks"):
        return list(transformer.resblocks)
    stages = [getattr(visual, f"layer{i}") for i in range(1, 5) if hasattr(visual, f"layer{i}")]
    if stages:
        return stages
    raise ConfigError(f"train_last_k: cannot find the blocks of vision tower {type(visual).__name__}")


def random_openclip(name: str, model_cfg: dict[str, Any]) -> OpenClipScorer:
    """The open_clip architecture ``model_cfg`` with random weights (torch's generator; seeded by
    ``seed_everything``), built by open_clip's own local-dir factory as ``openclip_from_checkpoint``
    rebuilds it, with metadata architecture ``{"model_name": name, "model_cfg": model_cfg}``."""
    check(isinstance(model_cfg, dict) and {"embed_dim", "vision_cfg", "text_cfg"} <= set(model_cfg),
          f"model_cfg must be an open_clip model config with embed_dim, vision_cfg and text_cfg, got {model_cfg!r}")
    quiet = logging.getLogger("open_clip")  # "initialized randomly": what was asked for
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with tempfile.TemporaryDirectory(prefix="flatplay-clip-") as tmp:
            Path(tmp, "open_clip_config.json").write_text(json.dumps({"model_cfg": model_cfg}))
            net = open_clip.create_model(f"local-dir:{tmp}", pretrained=None)
            tokenizer = open_clip.get_tokenizer(f"local-dir:{tmp}")
    except (TypeError, ValueError, KeyError, RuntimeError) as e:
        raise ConfigError(f"model_cfg: open_clip could not build the model ({str(e).splitlines()[0][:200]})") from None
    finally:
        quiet.setLevel(level)
    meta = scorer_metadata("openclip", {"model_name": name, "model_cfg": model_cfg}, [])
    return OpenClipScorer(net, tokenizer, meta=meta)
