"""The scorer checkpoint format: weights plus the metadata that travels with them.

Two containers hold the same content (docs/INTERFACES.md "Checkpoint metadata"):

* a portable export: a ``.safetensors`` file whose header ``__metadata__["flatplay"]`` is the
  metadata as a JSON string (written by :func:`save_export`);
* a Lightning ``.ckpt`` written by ``train/``: ``checkpoint["flatplay"]`` holds the metadata (a dict
  or its JSON string) and ``checkpoint["state_dict"]`` the weights, with the network's keys under
  the prefix ``net.``.

The metadata (version 1)::

    {"format": "flatplay-scorer", "version": 1, "kind": KIND,
     "architecture": {...the keys the kind's row requires...},
     "categories": [...], "prompts": {"prefix", "suffix"} (kinds with prompts only),
     "render": {"env", "params"} | null, "normalization": {"mean", "std"} | null, "train_config": {...}}

``KIND`` is a row of the kinds table (:mod:`flatplay.scorers.kinds`: ``flatnet`` with
``{"arch", "input_size", "num_classes"}``, ``openclip`` with ``{"model_name", "model_cfg"}``, or a
kind added with ``register_kind``). :func:`scorer_metadata` is the one function that writes
metadata (``train/`` and :func:`load_openclip` use it) and :func:`validate_meta` the one that
checks what is read, so what a writer makes is what a reader accepts. Files written by earlier
versions of flatplay hold the same version-1 metadata and load unchanged.

Reading never executes code from a file: safetensors holds only tensors, and other files are read
with ``torch.load(weights_only=True)``, which refuses any pickle that would build objects other
than tensors and plain containers (a crafted pickle is refused before anything in it runs).
"""

from __future__ import annotations

import json
import os
import pickle
import re
import warnings
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save

from flatplay import atomic
from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers.kinds import get_kind

FORMAT = "flatplay-scorer"
VERSION = 1
NET_PREFIX = "net."


def validate_meta(meta: Any, source: str = "metadata") -> dict[str, Any]:
    """Check ``meta`` against the version-1 schema; return it. Raises one-line errors naming ``source``."""
    if not isinstance(meta, dict):
        raise FlatplayError(f"{source}: scorer metadata must be a JSON object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise FlatplayError(f"{source}: not a flatplay scorer checkpoint (metadata format is "
                            f"{meta.get('format')!r}, expected {FORMAT!r})")
    if meta.get("version") != VERSION:
        raise FlatplayError(f"{source}: scorer metadata version {meta.get('version')!r} is not supported "
                            f"(this flatplay reads version {VERSION})")
    kind = meta.get("kind")
    if not isinstance(kind, str):
        raise FlatplayError(f"{source}: metadata kind must be a kind name, got {kind!r}")
    row = get_kind(kind, source)
    arch = meta.get("architecture")
    missing = [k for k in row.architecture if not isinstance(arch, dict) or k not in arch]
    if missing:
        raise FlatplayError(f"{source}: metadata architecture lacks {missing} for kind {kind!r}")
    cats = meta.get("categories")
    if not isinstance(cats, list) or not all(isinstance(c, str) for c in cats):
        raise FlatplayError(f"{source}: metadata categories must be a list of strings")
    if "num_classes" in row.architecture and len(cats) != int(arch["num_classes"]):
        raise FlatplayError(f"{source}: {len(cats)} categories but architecture num_classes is {arch['num_classes']}")
    norm = meta.get("normalization")
    if norm is not None and not (isinstance(norm, dict) and "mean" in norm and "std" in norm):
        raise FlatplayError(f"{source}: metadata normalization must be {{'mean': [...], 'std': [...]}} or null")
    render = meta.get("render")
    if render is not None and not (isinstance(render, dict) and "env" in render):
        raise FlatplayError(f"{source}: metadata render must be {{'env': ..., 'params': {{...}}}} or null")
    return meta


def scorer_metadata(kind: str, architecture: dict, categories: list[str], *, normalization: dict | None = None,
                    render: dict | None = None, prompts: dict | None = None,
                    train_config: dict | None = None) -> dict[str, Any]:
    """The version-1 metadata of a ``kind`` scorer, checked by :func:`validate_meta` (the one writer).

    ``prompts`` (``{"prefix", "suffix"}``) is stored for kinds with prompts (missing parts are
    ``""``) and refused for the others.
    """
    meta = {"format": FORMAT, "version": VERSION, "kind": kind, "architecture": dict(architecture),
            "categories": [str(c) for c in categories], "render": render, "normalization": normalization,
            "train_config": train_config or {}}
    if get_kind(kind, "metadata").prompts:
        meta["prompts"] = {"prefix": "", "suffix": "", **(prompts or {})}
    elif prompts:
        raise ConfigError(f"prompts: scorers of kind {kind!r} have fixed classes and no prompts")
    return validate_meta(meta)


make_meta = scorer_metadata  # the earlier name, still used by tests and benchmarks


def save_export(path: str | os.PathLike, state_dict: dict[str, torch.Tensor], meta: dict[str, Any]) -> Path:
    """Write a portable export: safetensors weights with the metadata in the header (atomically)."""
    path = Path(path)
    validate_meta(meta, str(path))
    tensors = {k: v.detach().to("cpu").contiguous().clone() for k, v in state_dict.items()}
    text = json.dumps(meta, default=atomic._json_default)
    atomic.write_bytes(path, save(tensors, metadata={"flatplay": text}))
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read a flatplay export or Lightning checkpoint -> ``(state_dict, meta)`` without executing code."""
    path = Path(path)
    if not path.is_file():
        raise FlatplayError(f"checkpoint {path}: no such file")
    if _is_safetensors(path):
        return _read_safetensors(path)
    return _read_torch(path)


def _is_safetensors(path: Path) -> bool:
    """A safetensors file starts with an 8-byte little-endian header length and a JSON object."""
    with open(path, "rb") as f:
        head = f.read(9)
    if len(head) < 9 or head[8:9] != b"{":
        return False
    return int.from_bytes(head[:8], "little") < path.stat().st_size


def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    try:
        with safe_open(str(path), framework="pt", device="cpu") as f:
            header = f.metadata() or {}
            state_dict = {k: f.get_tensor(k) for k in f.keys()}
    except SafetensorError as e:
        raise FlatplayError(f"checkpoint {path}: unreadable safetensors file ({e})") from None
    if "flatplay" not in header:
        raise FlatplayError(f"checkpoint {path}: a safetensors file without flatplay metadata (for plain "
                            "open_clip weights use 'openclip:MODEL:PATH' or 'openclip:local-dir:DIR')")
    try:
        meta = json.loads(header["flatplay"])
    except json.JSONDecodeError:
        raise FlatplayError(f"checkpoint {path}: its flatplay metadata is not valid JSON") from None
    return state_dict, validate_meta(meta, f"checkpoint {path}")


def safe_torch_load(path: str | os.PathLike) -> Any:
    """``torch.load(weights_only=True)`` with one-line errors; refuses pickles that would run code."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # pickle protocol notices
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"GLOBAL (\S+)", str(e))
        detail = f"it asks for {found.group(1)}" if found else "it uses pickle instructions outside the safe subset"
        raise FlatplayError(f"checkpoint {path}: refused, it holds objects other than tensors and plain "
                            f"containers, so loading it could run code ({detail})") from None
    except (RuntimeError, EOFError, OSError, ValueError) as e:
        raise FlatplayError(f"checkpoint {path}: not a readable torch checkpoint ({str(e).splitlines()[0][:160]})") from None


def _read_torch(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    ckpt = safe_torch_load(path)
    if not isinstance(ckpt, dict) or "flatplay" not in ckpt or "state_dict" not in ckpt:
        raise FlatplayError(f"checkpoint {path}: not a flatplay checkpoint (expected the keys 'flatplay' and "
                            "'state_dict' written by flatplay train)")
    meta = ckpt["flatplay"]
    if isinstance(meta, str):
        try:
            meta = json.loads(meta)
        except json.JSONDecodeError:
            raise FlatplayError(f"checkpoint {path}: its flatplay metadata is not valid JSON") from None
    meta = validate_meta(meta, f"checkpoint {path}")
    weights = ckpt["state_dict"]
    net = {k[len(NET_PREFIX):]: v for k, v in weights.items() if k.startswith(NET_PREFIX)}
    if not net:
        raise FlatplayError(f"checkpoint {path}: no weights under the prefix {NET_PREFIX!r} in its state_dict")
    return net, meta


def check_normalization(meta: dict[str, Any], channels: int) -> tuple[list[float], list[float]]:
    """``(mean, std)`` from the metadata, with defaults 0 / 1 when it has none."""
    norm = meta.get("normalization") or {"mean": [0.0] * channels, "std": [1.0] * channels}
    mean, std = list(map(float, norm["mean"])), list(map(float, norm["std"]))
    if any(s <= 0 for s in std):
        raise ConfigError(f"normalization: std must be positive, got {std}")
    return mean, std
