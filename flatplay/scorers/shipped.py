"""The scorer kinds that ship, as rows of the kinds table (:mod:`flatplay.scorers.kinds`), registered
with the same :func:`~flatplay.scorers.kinds.register_kind` call a user's kind makes.

``flatnet`` (the entropy-regularized classifiers, :mod:`flatplay.scorers.flatnet`), ``openclip``
(CLIP, :mod:`flatplay.scorers.openclip`) and ``ensemble`` (the mean belief of several scorers,
``ensemble:SPEC,SPEC``, :mod:`flatplay.scorers.ensemble`; specs only, no checkpoint files). The
loader modules import torch / open_clip, so the rows point at small functions here that import them
only when a scorer of that kind is loaded; the table itself imports none of them (the arrows point
one way: loader -> table).
"""

from __future__ import annotations

from typing import Any

from flatplay.scorers.kinds import LoadOptions, register_kind


def _flatnet_checkpoint(state_dict: dict[str, Any], meta: dict[str, Any], options: LoadOptions):
    from flatplay.scorers.flatnet import flatnet_from_checkpoint

    return flatnet_from_checkpoint(state_dict, meta, options)


def _openclip_checkpoint(state_dict: dict[str, Any], meta: dict[str, Any], options: LoadOptions):
    from flatplay.scorers.openclip import openclip_from_checkpoint

    return openclip_from_checkpoint(state_dict, meta, options)


def _ensemble_spec(rest: str, options: LoadOptions):
    from flatplay.scorers.ensemble import ensemble_from_spec

    return ensemble_from_spec(rest, options)


def _openclip_spec(rest: str, options: LoadOptions):
    from flatplay.scorers.openclip import openclip_from_spec

    return openclip_from_spec(rest, options)


# Size limits: far above any model of the thesis (flatnet inputs 28-58 px; CLIP up to ViT-bigG), far
# below what would exhaust a machine's memory. (The loaders also build each network on torch's meta
# device first and compare it with the file's weights, so no network is larger than its file.)
FLATNET_LIMITS = {"input_size": (1, 512), "num_classes": (2, 100_000), "members": (1, 64)}
OPENCLIP_LIMITS = {
    "model_cfg.embed_dim": (1, 16_384),
    **{f"model_cfg.vision_cfg.{k}": v for k, v in {"image_size": (1, 2048), "layers": (1, 256), "width": (1, 16_384),
                                                  "head_width": (1, 4096), "patch_size": (1, 1024)}.items()},
    **{f"model_cfg.text_cfg.{k}": v for k, v in {"context_length": (1, 8192), "vocab_size": (1, 1_000_000),
                                                "width": (1, 16_384), "heads": (1, 1024), "layers": (1, 256)}.items()},
}
register_kind("flatnet", architecture=("arch", "input_size", "num_classes"), from_checkpoint=_flatnet_checkpoint,
              limits=FLATNET_LIMITS)
register_kind("openclip", architecture=("model_name", "model_cfg"), from_checkpoint=_openclip_checkpoint,
              from_spec=_openclip_spec, prompts=True, limits=OPENCLIP_LIMITS)
register_kind("ensemble", architecture=(), from_spec=_ensemble_spec)
