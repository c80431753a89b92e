"""Tiny random reward models for tests (shared by the scorer, training, planning and compare tests).

* :func:`make_tiny_clip_dir` saves a random open_clip CLIP (embed 32, ViT of 2 layers, width 64,
  patch 16; text transformer of 2 layers, width 64, 2 heads) in open_clip's ``local-dir`` format and
  returns the spec ``"openclip:local-dir:PATH"`` for :func:`flatplay.scorers.load_scorer`.
* :func:`make_tiny_flatnet_export` saves a random compact flatnet with valid metadata for the
  default ShapeGridWorld parameters and returns the ``.safetensors`` path (itself a valid spec).

Both are deterministic in ``seed`` and take a few tens of milliseconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

TINY_CLIP_CFG = {
    "embed_dim": 32,
    "vision_cfg": {"image_size": 64, "layers": 2, "width": 64, "head_width": 32, "patch_size": 16},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2},
}


def tiny_clip_cfg(image_size: int = 64) -> dict:
    cfg = json.loads(json.dumps(TINY_CLIP_CFG))
    cfg["vision_cfg"]["image_size"] = image_size
    return cfg


def make_tiny_clip_dir(path, image_size: int = 64, seed: int = 0) -> str:
    """Build a random tiny open_clip model, save it to the folder ``path`` (``open_clip_config.json``
    + ``open_clip_model.safetensors``) and return ``"openclip:local-dir:PATH"``."""
    import open_clip
    from safetensors.torch import save_file

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    config = {"model_cfg": tiny_clip_cfg(image_size), "preprocess_cfg": {}}
    (path / "open_clip_config.json").write_text(json.dumps(config))
    torch.manual_seed(seed)
    model = open_clip.create_model(f"local-dir:{path}")  # no weights yet: random initialisation
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, str(path / "open_clip_model.safetensors"))
    return f"openclip:local-dir:{path}"


def make_tiny_flatnet_export(path, categories=tuple("0123456789"), arch: str = "compact", seed: int = 0,
                             env_params: dict | None = None, input_size: int | None = None) -> Path:
    """Save a random ``arch`` flatnet for ``categories`` with metadata for ShapeGridWorld with
    ``env_params`` (default: the default 28 x 28 grid rendered at 224 px) to the ``.safetensors`` file
    ``path``; ``input_size`` defaults to the grid width. Returns the path."""
    from flatplay.envs import make_core
    from flatplay.scorers.checkpoint import save_export, scorer_metadata
    from flatplay.scorers.flatnet import build_flatnet

    core = make_core("shapegrid", **(env_params or {}))
    input_size = int(core.params.width) if input_size is None else int(input_size)
    torch.manual_seed(seed)
    net = build_flatnet(arch, len(categories), input_size)
    meta = scorer_metadata("flatnet", {"arch": arch, "input_size": input_size, "num_classes": len(categories)},
                         list(categories), normalization={"mean": [0.5], "std": [0.5]},
                         render={"env": "shapegrid", "params": core.params_dict()},
                         train_config={"note": "random weights (tests)"})
    return save_export(path, net.state_dict(), meta)


def register_tiny_clip_model(folder, name: str = "flatplay-tiny-test", image_size: int = 64) -> str:
    """Register the tiny config as an open_clip built-in model ``name`` (for ``openclip:NAME:FILE``
    specs in tests) by writing ``folder/NAME.json``; returns ``name``."""
    import open_clip

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(tiny_clip_cfg(image_size)))
    if name not in open_clip.list_models():
        open_clip.add_model_config(folder / f"{name}.json")
    return name
