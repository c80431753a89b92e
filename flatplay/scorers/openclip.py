"""CLIP (open_clip) as a semantic reward model (thesis Sections 2.2, 2.3.2).

:class:`OpenClipScorer` implements :class:`~flatplay.scorers.base.EmbeddingScorer`: unit-norm image
and text embeddings ``Psi_I``, ``Psi_L`` (what the regularized similarity (2.22) needs) and
zero-shot logits ``logit_scale * S_c(Psi_I(o), Psi_L("{prefix}{category}{suffix}"))`` (2.5 before
the temperature). It is fast where planning needs it (Appendix F.2):

* renders go through :func:`~flatplay.scorers.preprocess.to_clip_tensor` (no PIL; no resize when
  the render already has the model's input size);
* identical images in a batch (rejected moves, repeated states) are embedded once (``dedupe``;
  free play's :class:`~flatplay.rewards.total.TotalReward` dedupes states itself and turns it off);
* text embeddings are computed once per prompt and cached;
* inputs larger than ``batch_size`` are run in chunks (:class:`~flatplay.scorers.device.Runner`:
  on CUDA pinned non-blocking copies, channels_last, autocast, one host sync per call;
  ``batch_size="auto"`` probes the device memory, ``compile=True`` uses ``torch.compile``);
  ``precision`` is ``fp32``, ``bf16`` or ``fp16`` (open_clip's low-precision weights with
  matching inputs).

Where the model comes from (all through open_clip's own factory, so a tiny random test model
and ViT-L/14 load through the same code): :func:`load_openclip` for ``MODEL:TAG``,
``MODEL:/path/weights`` (safetensors or a ``weights_only`` torch file), ``MODEL:random`` (random
weights, for tests and benchmarks) and ``local-dir:PATH`` (``open_clip_config.json`` + weights);
:func:`openclip_from_checkpoint` for a fine-tuned CLIP saved by flatplay (metadata kind
``"openclip"``). Both are the loaders of the ``openclip`` row of :mod:`flatplay.scorers.kinds`
(:func:`openclip_from_spec` reads the ``openclip:...`` spec).
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import tempfile
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch

from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers.checkpoint import check_weights_file, check_weights_fit, scorer_metadata
from flatplay.scorers.device import Runner, resolve_batch_size
from flatplay.scorers.kinds import LoadOptions, check_precision, torch_dtype
from flatplay.scorers.preprocess import check_crop, clip_affine, content_crop, to_clip_tensor

RANDOM = "random"
CACHE_ENV = "FLATPLAY_DOWNLOAD"  # set to 1 to let open_clip download weights that are not cached


class OpenClipScorer:
    """An open_clip model as an :class:`~flatplay.scorers.base.EmbeddingScorer`."""

    dedupes_images = True  # embed_images(images, dedupe=False) skips the duplicate search

    def __init__(self, model: torch.nn.Module, tokenizer: Any, *, meta: dict[str, Any],
                 categories: list[str] | None = None, prefix: str = "", suffix: str = "",
                 device: str = "cpu", precision: str = "fp32", batch_size: int | str = 256,
                 compile: bool = False):
        self.model = model.eval()
        self.tokenizer = tokenizer
        self.meta = meta
        self.device = torch.device(device)
        self.precision = precision
        self.input_dtype = torch_dtype(precision)
        if self.device.type == "cuda":  # cuDNN's tensor-core layout for the patch embedding
            self.model = self.model.to(memory_format=torch.channels_last)
        pp = dict(model.visual.preprocess_cfg)
        size = pp["size"]
        self.input_size: tuple[int, int] = (size, size) if isinstance(size, int) else tuple(size)
        self.mean, self.std = tuple(pp["mean"]), tuple(pp["std"])
        self.interpolation = pp.get("interpolation", "bicubic")
        if pp.get("resize_mode", "shortest") != "shortest":
            raise ConfigError(f"open_clip resize_mode {pp.get('resize_mode')!r} is not supported (only 'shortest')")
        self.logit_scale = float(model.logit_scale.detach().float().exp().item())
        self.categories: list[str] = list(categories or [])
        self.prefix, self.suffix = prefix, suffix
        self._text_cache: dict[str, np.ndarray] = {}
        self._embed_dim: int | None = None
        self._affine = clip_affine(self.mean, self.std, self.device)  # on the device once: no copy per chunk
        # a model trained on windows around what is drawn (metadata "crop") sees its input the same way
        self.crop = check_crop(meta.get("crop"), "crop")
        self.batch_size = resolve_batch_size(batch_size, self.device, self._probe)
        self.chunk_size = self.batch_size  # images per call: TotalReward draws chunk k+1 meanwhile
        self.runner = Runner(self._encode, self.device, self.input_dtype, self.batch_size, compile=compile)

    def _encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.model.encode_image(x, normalize=True)

    def _probe(self, n: int) -> None:
        images = np.full((n, *self.input_size, 3), 255, dtype=np.uint8)
        Runner(self._encode, self.device, self.input_dtype, n).run(self._input, images, n)

    def _input(self, images: np.ndarray) -> torch.Tensor:
        """One chunk of uint8 renders -> the normalised model input on the device (pinned host
        memory and a non-blocking copy on CUDA)."""
        if self.crop is not None:
            images = content_crop(np.asarray(images), self.input_size[0], **self.crop)
        x = torch.from_numpy(np.ascontiguousarray(images))
        if self.device.type == "cuda":
            x = x.pin_memory()
        return to_clip_tensor(x, self.input_size, self.mean, self.std, self.device, self.interpolation,
                              affine=self._affine)

    # --- embeddings ------------------------------------------------------------------------------
    def embed_images(self, images: np.ndarray, dedupe: bool = True) -> np.ndarray:
        """``uint8 [N, h, w, 3]`` -> unit-norm ``float32 [N, E]``; identical images embedded once
        (``dedupe=False``: every image, for callers whose images are distinct already)."""
        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
            raise ConfigError(f"images: expected uint8 [N, h, w, 3], got {images.dtype} {list(images.shape)}")
        if not len(images):
            return np.zeros((0, self.embed_dim), np.float32)
        if not dedupe:
            return self.runner.run(self._input, images, len(images))
        first, inverse = unique_rows(images)
        return self.runner.run(self._input, images[first], len(first))[inverse]

    @torch.inference_mode()
    def embed_texts(self, texts: list[str]) -> np.ndarray:
        """Prompts -> unit-norm ``float32 [T, E]``; each prompt is encoded once and cached."""
        if isinstance(texts, str):
            raise ConfigError("texts: expected a list of prompts, not one string")
        todo = list(dict.fromkeys(t for t in texts if t not in self._text_cache))
        for start in range(0, len(todo), self.batch_size):
            chunk = todo[start:start + self.batch_size]
            tokens = self.tokenizer(chunk).to(self.device)
            feats = self.model.encode_text(tokens, normalize=True).float().cpu().numpy()
            self._text_cache.update(zip(chunk, feats))
        if not texts:
            return np.zeros((0, self.embed_dim), np.float32)
        return np.stack([self._text_cache[t] for t in texts])

    @property
    def embed_dim(self) -> int:
        """E, the length of an embedding."""
        if self._embed_dim is None:
            self._embed_dim = int(self.embed_texts([""]).shape[-1])
        return self._embed_dim

    # --- Scorer ----------------------------------------------------------------------------------
    @property
    def prompts(self) -> list[str]:
        return [f"{self.prefix}{c}{self.suffix}" for c in self.categories]

    def logits(self, images: np.ndarray) -> np.ndarray:
        """Zero-shot logits ``logit_scale * S_c(image, prompt)`` ``float32 [N, C]`` over ``categories``."""
        if not self.categories:
            raise ConfigError("categories: this CLIP scorer has none; pass categories= to load_scorer")
        return (self.logit_scale * (self.embed_images(images) @ self.embed_texts(self.prompts).T)).astype(np.float32)

    def __repr__(self) -> str:
        return (f"OpenClipScorer({self.meta['architecture']['model_name']}, {self.input_size}, {self.device}, "
                f"{self.precision}, {len(self.categories)} categories)")


def fingerprints(flat: np.ndarray) -> np.ndarray:
    """A 64-bit fingerprint per row of ``uint8 [N, L]``: the rows' 8-byte words times fixed odd
    weights, summed modulo 2^64 (position-dependent, so shifted copies differ; about 3x faster than
    a BLAKE2 digest of the bytes). Equal rows have equal fingerprints; the converse is checked."""
    n, length = flat.shape
    whole = length // 8 * 8
    weights = np.random.default_rng(length).integers(1, 2**63, size=whole // 8, dtype=np.uint64) | np.uint64(1)
    words = np.ascontiguousarray(flat[:, :whole]).view(np.uint64)
    out = (words * weights).sum(axis=1, dtype=np.uint64)
    if whole < length:
        tail = flat[:, whole:].astype(np.uint64) * np.arange(1, length - whole + 1, dtype=np.uint64)
        out = out ^ tail.sum(axis=1, dtype=np.uint64)
    return out


def unique_rows(images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first, inverse)`` such that ``images[first][inverse] == images``; rows compared exactly.

    Rows are grouped by a 64-bit :func:`fingerprints`; a fingerprint match is confirmed by
    comparing the pixels, so two different images are never merged.
    """
    flat = np.ascontiguousarray(images).reshape(len(images), -1)
    seen: dict[int, list[int]] = {}
    first: list[int] = []
    inverse = np.empty(len(images), dtype=np.int64)
    for i, (row, fp) in enumerate(zip(flat, fingerprints(flat).tolist())):
        bucket = seen.setdefault(fp, [])
        for u in bucket:
            if np.array_equal(flat[first[u]], row):
                inverse[i] = u
                break
        else:
            bucket.append(len(first))
            inverse[i] = len(first)
            first.append(i)
    return np.asarray(first, dtype=np.int64), inverse


# --- loading -------------------------------------------------------------------------------------
def cached_tag_file(model_name: str, tag: str) -> str | None:
    """The local file holding open_clip's weights for ``model_name:tag`` if they are cached, else None."""
    import open_clip

    cfg = open_clip.get_pretrained_cfg(model_name, tag)
    if cfg.get("file"):
        return cfg["file"] if os.path.isfile(cfg["file"]) else None
    if cfg.get("hf_hub"):
        try:
            from huggingface_hub import try_to_load_from_cache
        except ImportError:
            return None
        repo, filename = os.path.split(cfg["hf_hub"])  # "org/name/" -> ("org/name", ""): the default file
        names = [filename] if filename else ["open_clip_model.safetensors", "open_clip_pytorch_model.bin"]
        for name in names:
            stem = os.path.splitext(name)[0]
            for candidate in (stem + ".safetensors", name):
                hit = try_to_load_from_cache(repo, candidate)
                if isinstance(hit, str) and os.path.isfile(hit):
                    return hit
    if cfg.get("url"):
        hit = os.path.join(os.path.expanduser("~/.cache/clip"), os.path.basename(cfg["url"]))
        if os.path.isfile(hit):
            return hit
    return None


def _create(model_name: str, *, pretrained: str | None, precision: str, device: str,
            what: str, **kwargs: Any) -> torch.nn.Module:
    """open_clip.create_model with one-line errors for what users get wrong."""
    import open_clip

    quiet = logging.getLogger("open_clip")  # "initialized randomly" etc.: expected here, not news to a user
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        return open_clip.create_model(model_name, pretrained=pretrained, precision=precision, device=device,
                                      weights_only=True, **kwargs)
    except pickle.UnpicklingError:
        raise FlatplayError(f"{what}: refused, the weights file holds objects other than tensors and plain "
                            "containers, so loading it could run code") from None
    except (RuntimeError, ValueError, FileNotFoundError, KeyError, TypeError, AttributeError) as e:
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise FlatplayError(f"{what}: open_clip could not build the model ({msg[:200]})") from None
    finally:
        quiet.setLevel(level)


def _tokenizer(model_name: str) -> Any:
    import open_clip

    return open_clip.get_tokenizer(model_name)


def _meta_for(model_name: str, model_cfg: dict | None, categories, prefix, suffix, pp: dict) -> dict:
    return scorer_metadata("openclip", {"model_name": model_name, "model_cfg": model_cfg}, list(categories or []),
                     normalization={"mean": list(pp["mean"]), "std": list(pp["std"])},
                     prompts={"prefix": prefix, "suffix": suffix})


def load_openclip(model: str, pretrained: str | None, *, device: str = "cpu", precision: str = "fp32",
                  batch_size: int | str = 256, categories: list[str] | None = None, prefix: str = "",
                  suffix: str = "", compile: bool = False) -> OpenClipScorer:
    """An :class:`OpenClipScorer` for ``openclip:MODEL:PRETRAINED`` or ``openclip:local-dir:PATH``.

    ``model="local-dir"`` with ``pretrained=PATH`` reads open_clip's folder format. Otherwise
    ``pretrained`` is an open_clip tag (used only when its weights are cached here, unless
    ``FLATPLAY_DOWNLOAD=1`` allows open_clip to download them), a local weights file, or ``random``.
    """
    import open_clip

    check_precision(precision)
    spec = f"openclip:{model}:{pretrained}"
    kwargs: dict[str, Any] = {}
    if model == "local-dir":
        path = Path(pretrained or "")
        if not (path / "open_clip_config.json").is_file():
            raise FlatplayError(f"scorer {spec}: {path} is not an open_clip local-dir "
                                "(a folder with open_clip_config.json and weights)")
        name, weights = f"local-dir:{path}", None
        model_cfg = json.loads((path / "open_clip_config.json").read_text()).get("model_cfg")
        if not any(path.glob(p) for p in ("*.safetensors", "*.bin", "*.pth")):
            raise FlatplayError(f"scorer {spec}: no weights file (*.safetensors, *.bin, *.pth) in {path}")
        for file in sorted(f for p in ("*.safetensors", "*.bin", "*.pth") for f in path.glob(p)):
            check_weights_file(file, f"scorer {spec}")  # what its name says, before open_clip reads it
    else:
        if open_clip.get_model_config(model) is None:
            raise ConfigError(f"scorer {spec}: unknown open_clip model {model!r} (see open_clip.list_models())")
        name, model_cfg = model, None
        if pretrained in (None, "", RANDOM):
            weights = None
        elif os.path.isfile(pretrained):
            weights = str(check_weights_file(pretrained, f"scorer {spec}"))
        elif open_clip.get_pretrained_cfg(model, pretrained):
            tag_cfg = open_clip.get_pretrained_cfg(model, pretrained)
            weights = cached_tag_file(model, pretrained)
            if weights is None and os.environ.get(CACHE_ENV) == "1":
                weights = pretrained  # let open_clip download it
            elif weights is None:
                raise FlatplayError(
                    f"scorer {spec}: no weights for {model}:{pretrained} are cached here and nothing can be "
                    f"downloaded; pass a local weights file (openclip:{model}:/path/to/weights.safetensors), an "
                    f"open_clip folder (openclip:local-dir:PATH), or set {CACHE_ENV}=1 where the network is reachable")
            else:  # a cached file: open_clip then needs the tag's settings from us
                kwargs["force_quick_gelu"] = bool(tag_cfg.get("quick_gelu", False))
                kwargs["force_preprocess_cfg"] = {k: tag_cfg[k] for k in ("mean", "std", "interpolation",
                                                                         "resize_mode") if k in tag_cfg}
        elif os.sep in pretrained or "." in pretrained:
            raise FlatplayError(f"scorer {spec}: weights file {pretrained} does not exist")
        else:
            tags = open_clip.list_pretrained_tags_by_model(model)
            raise ConfigError(f"scorer {spec}: {pretrained!r} is neither a file nor an open_clip tag of {model} "
                              f"(tags: {', '.join(tags) or 'none'}; or 'random')")
    net = _create(name, pretrained=weights, precision=precision, device=device, what=f"scorer {spec}", **kwargs)
    meta = _meta_for(name if model == "local-dir" else model, model_cfg, categories, prefix, suffix,
                     net.visual.preprocess_cfg)
    return OpenClipScorer(net, _tokenizer(name), meta=meta, categories=categories, prefix=prefix, suffix=suffix,
                          device=device, precision=precision, batch_size=batch_size, compile=compile)


def openclip_from_spec(rest: str, options: LoadOptions) -> OpenClipScorer:
    """The ``openclip`` row's spec loader: ``rest`` is ``MODEL:PRETRAINED`` or ``local-dir:PATH``."""
    model, sep, pretrained = rest.partition(":")
    if not model or not sep or not pretrained:
        raise ConfigError(f"scorer: {options.source!r} must be openclip:MODEL:PRETRAINED (a tag, a weights file or "
                          "'random') or openclip:local-dir:PATH")
    return load_openclip(model, pretrained, device=options.device, precision=options.precision,
                         batch_size=options.batch_size, categories=options.categories, prefix=options.prefix,
                         suffix=options.suffix, compile=options.compile)


def openclip_from_checkpoint(state_dict: dict[str, torch.Tensor], meta: dict[str, Any],
                             options: LoadOptions) -> OpenClipScorer:
    """A fine-tuned CLIP saved by flatplay (metadata kind ``"openclip"``) as an :class:`OpenClipScorer`.

    The architecture is ``model_name`` (an open_clip built-in) or, when ``model_cfg`` is given, that
    open_clip config, built through open_clip's own local-dir loader; the weights are then loaded
    strictly. Categories and prompts default to those in the metadata (``options`` override them
    when given).
    """
    import open_clip

    precision, device, source = check_precision(options.precision), options.device, options.source
    arch = meta["architecture"]
    prompts = meta.get("prompts") or {}
    prefix = options.prefix or prompts.get("prefix", "")
    suffix = options.suffix or prompts.get("suffix", "")
    categories = list(meta["categories"]) if options.categories is None else options.categories
    what = f"checkpoint {source}"
    if not isinstance(arch["model_name"], str) or not isinstance(arch["model_cfg"], (dict, type(None))):
        raise FlatplayError(f"{what}: metadata architecture.model_name must be a string and model_cfg an object or null")
    fit = f"{what}: its weights do not fit the {arch['model_name']} architecture in its metadata"
    if arch.get("model_cfg"):
        with tempfile.TemporaryDirectory(prefix="flatplay-clip-") as tmp:
            config = {"model_cfg": arch["model_cfg"]}
            if meta.get("normalization"):
                config["preprocess_cfg"] = {k: meta["normalization"][k] for k in ("mean", "std")}
            Path(tmp, "open_clip_config.json").write_text(json.dumps(config))
            build = partial(_create, f"local-dir:{tmp}", pretrained=None, precision=precision, what=what)
            check_weights_fit(partial(build, device="meta"), state_dict, fit)  # nothing allocated before the check
            net = build(device=device)
            tokenizer = _tokenizer(f"local-dir:{tmp}")
    else:
        if open_clip.get_model_config(arch["model_name"]) is None:
            raise FlatplayError(f"{what}: unknown open_clip model {arch['model_name'][:80]!r} and no model_cfg")
        force = {"force_preprocess_cfg": {k: meta["normalization"][k] for k in ("mean", "std")}} \
            if meta.get("normalization") else {}
        build = partial(_create, arch["model_name"], pretrained=None, precision=precision, what=what, **force)
        check_weights_fit(partial(build, device="meta"), state_dict, fit)
        net = build(device=device)
        tokenizer = _tokenizer(arch["model_name"])
    try:
        net.load_state_dict(state_dict, strict=True)
    except RuntimeError as e:
        raise FlatplayError(f"{fit} ({str(e).splitlines()[0][:160]})") from None
    return OpenClipScorer(net, tokenizer, meta=meta, categories=categories, prefix=prefix, suffix=suffix,
                          device=device, precision=precision, batch_size=options.batch_size,
                          compile=options.compile)
