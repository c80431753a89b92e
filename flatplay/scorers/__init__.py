"""Reward models: the Scorer protocol and :func:`load_scorer`, the only way to get one.

Spec forms (docs/INTERFACES.md "Scorers"):

=================================  =========================================================
``path/to/model.ckpt``             a Lightning checkpoint written by ``flatplay train``
``path/to/model.safetensors``      a portable export (:func:`checkpoint.save_export`)
``openclip:MODEL:TAG``             open_clip weights by tag, e.g. ``openclip:ViT-L-14:openai``
                                   (only where cached; ``FLATPLAY_DOWNLOAD=1`` allows a download)
``openclip:MODEL:/path/weights``   open_clip weights from a local file
``openclip:MODEL:random``          random weights (tests, benchmarks)
``openclip:local-dir:PATH``        open_clip's folder format (``open_clip_config.json`` + weights)
``builtin:NAME``                   ``flatplay/scorers/builtin/NAME.safetensors``
``ensemble:SPEC,SPEC,...``         the members' mean belief (:mod:`flatplay.scorers.ensemble`)
``KIND:REST``                      a kind registered with a spec loader (``from_spec``)
=================================  =========================================================

Which loader runs comes from one table, :mod:`flatplay.scorers.kinds`: a spec prefix or a
checkpoint's metadata ``kind`` names a row, and :func:`register_kind` adds one (docs/INTERFACES.md
"How to add a scorer kind"). Loading never executes code from a file (safetensors, or
``torch.load(weights_only=True)``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers.base import EmbeddingScorer, Scorer
from flatplay.scorers.kinds import (PRECISIONS, LoadOptions, ScorerKind, check_precision, get_kind, kind_names,
                                    register_kind, spec_kind, spec_prefixes)
from flatplay.scorers import shipped  # noqa: F401  (registers the kinds that ship: flatnet, openclip)

BUILTIN_DIR = Path(__file__).parent / "builtin"
CHECKPOINT_SUFFIXES = (".ckpt", ".safetensors", ".pt", ".pth")

__all__ = ["PRECISIONS", "EmbeddingScorer", "LoadOptions", "Scorer", "ScorerKind", "builtin_names", "kind_names",
           "load_scorer", "register_kind"]


def builtin_names() -> list[str]:
    """Names usable as ``builtin:NAME``."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.safetensors"))


def load_scorer(spec: str, *, device: str = "cpu", precision: str = "fp32", batch_size: int | str = 256,
                categories: list[str] | None = None, prefix: str = "", suffix: str = "",
                compile: bool = False) -> Scorer:
    """The scorer named by ``spec`` (see the module docstring for the forms).

    ``categories``/``prefix``/``suffix`` set the zero-shot prompts of CLIP scorers (a fine-tuned
    CLIP checkpoint brings its own, which these override when given). Classifier scorers (kinds
    without prompts, e.g. flatnet) have fixed classes: ``categories`` may only repeat them, and
    prompts are refused. ``batch_size="auto"`` picks it for the device and ``compile`` runs the
    network through ``torch.compile`` (:mod:`flatplay.scorers.device`).
    """
    if not isinstance(spec, str) or not spec:
        raise ConfigError(f"scorer: expected a spec string, got {spec!r}")
    whole = isinstance(batch_size, int) and not isinstance(batch_size, bool)
    if batch_size != "auto" and not (whole and batch_size >= 1):
        raise ConfigError(f"batch_size: expected a positive integer or 'auto', got {batch_size!r}")
    if not isinstance(compile, bool):
        raise ConfigError(f"compile: expected true or false, got {compile!r}")
    check_precision(precision)
    _check_device(device)
    if categories is not None:
        if isinstance(categories, str) or not all(isinstance(c, str) for c in categories) or not categories:
            raise ConfigError(f"categories: expected a non-empty list of names, got {categories!r}")
        categories = list(categories)
    options = LoadOptions(source=spec, device=device, precision=precision, batch_size=batch_size,
                          categories=categories, prefix=prefix, suffix=suffix, compile=compile)

    if spec.startswith("builtin:"):
        name = spec[len("builtin:"):]
        path = BUILTIN_DIR / f"{name}.safetensors"
        if not name or not path.is_file():
            raise ConfigError(f"scorer: no builtin model {name!r} (available: {', '.join(builtin_names()) or 'none'})")
        return _from_checkpoint(path, options)
    by_prefix = spec_kind(spec)
    if by_prefix is not None:
        row, rest = by_prefix
        return row.from_spec(rest, options)
    path = Path(spec)
    if path.suffix in CHECKPOINT_SUFFIXES or path.exists():
        if path.is_dir():
            raise FlatplayError(f"scorer: {spec} is a folder, not a checkpoint file (an open_clip folder is "
                                "openclip:local-dir:PATH)")
        if not path.exists():
            raise FlatplayError(f"scorer: checkpoint file {spec} does not exist")
        return _from_checkpoint(path, options)
    prefixes = ", ".join(f"{p}:..." for p in spec_prefixes())
    raise ConfigError(f"scorer: cannot read spec {spec!r}; expected a .ckpt/.safetensors file, builtin:NAME or a "
                      f"registered prefix ({prefixes}), e.g. openclip:MODEL:PRETRAINED or openclip:local-dir:PATH")


def _check_device(device: str) -> None:
    import torch  # not at the top: `import flatplay.scorers` stays light

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"device: {device!r} is not a torch device (e.g. 'cpu', 'cuda', 'cuda:1')") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device: {device!r} requested but CUDA is not available here")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ConfigError(f"device: {device!r} requested but this machine has {torch.cuda.device_count()} CUDA "
                          f"device(s) (cuda:0 .. cuda:{torch.cuda.device_count() - 1})")


def _from_checkpoint(path: Path, options: LoadOptions) -> Scorer:
    """Read ``path`` and hand it to the loader of its metadata's kind (classifier options checked here)."""
    from flatplay.scorers.checkpoint import read_checkpoint  # imports torch: only when a file is loaded

    state_dict, meta = read_checkpoint(path)
    row = get_kind(meta["kind"], f"checkpoint {path}")
    if row.from_checkpoint is None:
        raise FlatplayError(f"checkpoint {path}: scorer kind {row.name!r} loads from {row.name}:... specs only, "
                            "not from checkpoint files")
    if not row.prompts:
        if options.prefix or options.suffix:
            raise ConfigError(f"prefix/suffix: {path} is a {row.name} classifier with fixed classes; prompts apply "
                              "to CLIP scorers only")
        if options.categories is not None and options.categories != meta["categories"]:
            raise ConfigError(f"categories: {path} is a {row.name} classifier with the classes "
                              f"{meta['categories']}; got {options.categories}")
    return row.from_checkpoint(state_dict, meta, dataclasses.replace(options, source=str(path)))
