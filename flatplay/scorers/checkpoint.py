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
import math
import os
import pickle
import re
import stat
import struct
import warnings
import zipfile
from pathlib import Path
from typing import Any, Callable

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save

from flatplay import atomic
from flatplay.errors import ConfigError, FlatplayError
from flatplay.scorers.kinds import check_limits, get_kind
from flatplay.scorers.preprocess import check_crop

FORMAT = "flatplay-scorer"
VERSION = 1
NET_PREFIX = "net."


def validate_meta(meta: Any, source: str = "metadata") -> dict[str, Any]:
    """Check ``meta`` against the version-1 schema; return it. Raises one-line errors naming ``source``.

    Every value a loader or a command reads is checked here, before any network is built: the
    kind's architecture keys and their size limits (:func:`flatplay.scorers.kinds.check_limits`),
    the categories, the normalisation, the render spec and the prompts."""
    if not isinstance(meta, dict):
        raise FlatplayError(f"{source}: scorer metadata must be a JSON object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise FlatplayError(f"{source}: not a flatplay scorer checkpoint (metadata format is "
                            f"{_short(meta.get('format'))}, expected {FORMAT!r})")
    if meta.get("version") != VERSION:
        raise FlatplayError(f"{source}: scorer metadata version {_short(meta.get('version'))} is not supported "
                            f"(this flatplay reads version {VERSION})")
    kind = meta.get("kind")
    if not isinstance(kind, str):
        raise FlatplayError(f"{source}: metadata kind must be a kind name, got {_short(kind)}")
    row = get_kind(kind, source)
    arch = meta.get("architecture")
    if not isinstance(arch, dict):
        raise FlatplayError(f"{source}: metadata architecture must be a JSON object, got {type(arch).__name__}")
    missing = [k for k in row.architecture if k not in arch]
    if missing:
        raise FlatplayError(f"{source}: metadata architecture lacks {missing} for kind {kind!r}")
    check_limits(row, arch, source)
    cats = meta.get("categories")
    if not isinstance(cats, list) or not all(isinstance(c, str) for c in cats):
        raise FlatplayError(f"{source}: metadata categories must be a list of strings")
    if "num_classes" in row.architecture and len(cats) != arch["num_classes"]:
        raise FlatplayError(f"{source}: {len(cats)} categories but architecture num_classes is {arch['num_classes']}")
    _check_normalization_meta(meta.get("normalization"), source)
    render = meta.get("render")
    if render is not None and not (isinstance(render, dict) and isinstance(render.get("env"), (str, type(None)))
                                   and isinstance(render.get("params"), (dict, type(None)))):
        raise FlatplayError(f"{source}: metadata render must be {{'env': ..., 'params': {{...}}}} or null")
    try:
        check_crop(meta.get("crop"), f"{source}: metadata crop")
    except ConfigError as e:
        raise FlatplayError(str(e)) from None
    prompts = meta.get("prompts")
    if prompts is not None and not (isinstance(prompts, dict) and all(
            isinstance(prompts.get(k, ""), str) for k in ("prefix", "suffix"))):
        raise FlatplayError(f"{source}: metadata prompts must be {{'prefix': str, 'suffix': str}} or null")
    return meta


def _check_normalization_meta(norm: Any, source: str) -> None:
    if norm is None:
        return
    parts = [norm.get(k) for k in ("mean", "std")] if isinstance(norm, dict) else [None, None]
    ok = all(isinstance(p, list) and 1 <= len(p) <= 4 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p) for p in parts)
    if not ok or len(parts[0]) != len(parts[1]):
        raise FlatplayError(f"{source}: metadata normalization must be {{'mean': [...], 'std': [...]}} (1 to 4 "
                            "finite numbers each, as many means as stds) or null")
    if any(v <= 0 for v in parts[1]):
        raise FlatplayError(f"{source}: metadata normalization std must be positive, got {parts[1]}")


def scorer_metadata(kind: str, architecture: dict, categories: list[str], *, normalization: dict | None = None,
                    render: dict | None = None, prompts: dict | None = None,
                    train_config: dict | None = None, crop: dict | None = None) -> dict[str, Any]:
    """The version-1 metadata of a ``kind`` scorer, checked by :func:`validate_meta` (the one writer).

    ``prompts`` (``{"prefix", "suffix"}``) is stored for kinds with prompts (missing parts are
    ``""``) and refused for the others. ``crop`` (``{"min_side", "margin"}``,
    :func:`flatplay.scorers.preprocess.content_crop`) is stored only when given: the model sees a
    window around what is drawn, not the whole render.
    """
    meta = {"format": FORMAT, "version": VERSION, "kind": kind, "architecture": dict(architecture),
            "categories": [str(c) for c in categories], "render": render, "normalization": normalization,
            "train_config": train_config or {}}
    if crop is not None:
        meta["crop"] = dict(crop)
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
    """Read a flatplay export or Lightning checkpoint -> ``(state_dict, meta)`` without executing code.

    What the file is comes from its first bytes, not its name: a safetensors header, or a zip
    archive (the format of ``torch.save``). Anything else (an empty file, text, random bytes, a bare
    pickle, a pre-1.6 torch file) is refused with one line, as is a folder or a missing file."""
    path = Path(path)
    head = _head(path)
    if _is_safetensors(head, path):
        return _read_safetensors(path)
    if head.startswith(ZIP_MAGIC):
        return _read_torch(path)
    raise FlatplayError(_not_a_checkpoint(path, head))


def check_file(path: str | os.PathLike, what: str = "checkpoint") -> Path:
    """``path`` if it names a readable, non-empty regular file; else a one-line error (missing, a
    folder, empty, unreadable)."""
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FlatplayError(f"{what} {path}: no such file") from None
    except OSError as e:
        raise FlatplayError(f"{what} {path}: cannot be read ({e.strerror or e})") from None
    if stat.S_ISDIR(st.st_mode):
        raise FlatplayError(f"{what} {path}: is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise FlatplayError(f"{what} {path}: not a regular file")
    if st.st_size == 0:
        raise FlatplayError(f"{what} {path}: the file is empty")
    if not os.access(path, os.R_OK):
        raise FlatplayError(f"{what} {path}: cannot be read (permission denied)")
    return path


ZIP_MAGIC = b"PK\x03\x04"  # torch.save's format (a zip archive of a pickle and the tensor data)


def _head(path: Path, n: int = 16) -> bytes:
    check_file(path)
    try:
        with open(path, "rb") as f:
            return f.read(n)
    except OSError as e:
        raise FlatplayError(f"checkpoint {path}: cannot be read ({e.strerror or e})") from None


def _is_safetensors(head: bytes, path: Path) -> bool:
    """A safetensors file starts with an 8-byte little-endian header length and a JSON object."""
    if len(head) < 9 or head[8:9] != b"{":
        return False
    return int.from_bytes(head[:8], "little") + 8 <= path.stat().st_size


def _not_a_checkpoint(path: Path, head: bytes) -> str:
    if path.suffix == ".safetensors":
        return (f"checkpoint {path}: not a safetensors file (it does not start with a safetensors header; "
                "damaged, truncated, or another format under this name)")
    if head[:1] == b"\x80":
        return (f"checkpoint {path}: refused, it is a bare pickle (or a pre-1.6 torch file), not a zip-format "
                "torch checkpoint or a safetensors file; loading it could run code")
    return (f"checkpoint {path}: not a readable torch checkpoint or safetensors file (it starts with neither a "
            "zip archive nor a safetensors header: damaged, truncated, or another kind of file)")


def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    try:
        with safe_open(str(path), framework="pt", device="cpu") as f:
            header = f.metadata() or {}
            state_dict = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise FlatplayError(f"checkpoint {path}: unreadable safetensors file ({_first_line(e)})") from None
    if "flatplay" not in header:
        raise FlatplayError(f"checkpoint {path}: a safetensors file without flatplay metadata (for plain "
                            "open_clip weights use 'openclip:MODEL:PATH' or 'openclip:local-dir:DIR')")
    return state_dict, validate_meta(parse_metadata(header["flatplay"], path), f"checkpoint {path}")


def parse_metadata(text: Any, path: str | os.PathLike) -> Any:
    """Metadata as stored (a dict, or its JSON string) -> the object; a one-line error for bad JSON."""
    if not isinstance(text, str):
        return text
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise FlatplayError(f"checkpoint {path}: its flatplay metadata is not valid JSON") from None


# what torch's weights-only unpickler raises on a damaged pickle (besides UnpicklingError)
_UNPICKLE_ERRORS = (RuntimeError, EOFError, OSError, ValueError, KeyError, IndexError, TypeError, AttributeError,
                    struct.error, OverflowError, MemoryError)
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError, KeyError, struct.error,
               NotImplementedError, RuntimeError)


def check_torch_archive(path: str | os.PathLike) -> None:
    """Refuse a damaged or hostile torch zip file before torch parses it: the archive must be
    readable, its members stored uncompressed (as ``torch.save`` writes them, so no member unpacks
    to more than the file holds) and every member's CRC-32 must match (a flipped or truncated byte
    anywhere is named here instead of surfacing as a confusing error or as silently wrong weights)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            if not any(i.filename.endswith("data.pkl") for i in infos):
                raise FlatplayError(f"checkpoint {path}: a zip archive, but not a torch checkpoint (no data.pkl)")
            for info in infos:
                if info.compress_type != zipfile.ZIP_STORED or info.file_size > path.stat().st_size:
                    raise FlatplayError(f"checkpoint {path}: refused, archive member {info.filename!r} is "
                                        "compressed or larger than the file (torch.save stores members as they are)")
            for info in infos:
                if info.CRC == 0:  # written with torch's CRC-32 switched off: nothing to compare
                    continue
                with archive.open(info) as member:  # zipfile compares the CRC-32 at the end of the member
                    while member.read(1 << 24):
                        pass
    except _ZIP_ERRORS as e:
        raise FlatplayError(f"checkpoint {path}: damaged or truncated torch checkpoint ({_first_line(e)})") from None


def check_weights_file(path: str | os.PathLike, what: str) -> Path:
    """Check a plain weights file that another library (open_clip) will read, by its first bytes,
    before that library runs: a ``.safetensors`` name must hold a safetensors header, any other name
    an intact zip-format torch archive (:func:`check_torch_archive`). A pickle under a safetensors
    name, a bare pickle or pre-1.6 torch file (refused: loading it could run code), text or random
    bytes are one line starting with ``what``."""
    path = Path(path)
    try:
        head = _head(path)
        if path.suffix == ".safetensors" or _is_safetensors(head, path):
            if not _is_safetensors(head, path):
                raise FlatplayError(_not_a_checkpoint(path, head))
            return path
        if not head.startswith(ZIP_MAGIC):
            raise FlatplayError(_not_a_checkpoint(path, head))
        check_torch_archive(path)
    except FlatplayError as e:
        raise FlatplayError(f"{what}: {e}") from None
    return path


def safe_torch_load(path: str | os.PathLike) -> Any:
    """``torch.load(weights_only=True)`` of a torch zip checkpoint with one-line errors: refuses
    pickles that would run code and damaged archives (:func:`check_torch_archive`) before torch
    parses them. The file's bytes decide its format, never its name."""
    path = Path(path)
    head = _head(path)
    if not head.startswith(ZIP_MAGIC):
        raise FlatplayError(_not_a_checkpoint(path, head) if not _is_safetensors(head, path) else
                            f"checkpoint {path}: a safetensors export (weights and metadata only), not a torch "
                            "checkpoint with training state")
    check_torch_archive(path)
    try:
        with warnings.catch_warnings(), open(path, "rb") as f:  # a file object: torch does not guess by the name
            warnings.simplefilter("ignore", UserWarning)  # pickle protocol notices
            return torch.load(f, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"GLOBAL (\S+)", str(e))
        detail = f"it asks for {found.group(1)}" if found else "it uses pickle instructions outside the safe subset"
        raise FlatplayError(f"checkpoint {path}: refused, it holds objects other than tensors and plain "
                            f"containers, so loading it could run code ({detail})") from None
    except _UNPICKLE_ERRORS as e:
        raise FlatplayError(f"checkpoint {path}: not a readable torch checkpoint ({_first_line(e)})") from None


def _read_torch(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    ckpt = safe_torch_load(path)
    if not isinstance(ckpt, dict) or "flatplay" not in ckpt or not isinstance(ckpt.get("state_dict"), dict):
        raise FlatplayError(f"checkpoint {path}: not a flatplay checkpoint (expected the keys 'flatplay' and "
                            "'state_dict' written by flatplay train)")
    meta = validate_meta(parse_metadata(ckpt["flatplay"], path), f"checkpoint {path}")
    weights = ckpt["state_dict"]
    net = {k[len(NET_PREFIX):]: v for k, v in weights.items() if isinstance(k, str) and k.startswith(NET_PREFIX)}
    if not net:
        raise FlatplayError(f"checkpoint {path}: no weights under the prefix {NET_PREFIX!r} in its state_dict")
    bad = next((k for k, v in net.items() if not isinstance(v, torch.Tensor)), None)
    if bad is not None:
        raise FlatplayError(f"checkpoint {path}: state_dict entry {NET_PREFIX}{bad} is not a tensor")
    return net, meta


def check_weights_fit(build: Callable[[], torch.nn.Module], state_dict: dict[str, torch.Tensor], what: str) -> None:
    """Build a network on torch's meta device (no memory) and refuse ``state_dict`` unless its names
    and shapes are exactly the network's; the loaders call it before building the real network, so a
    network is never larger than the weights its file holds."""
    with torch.device("meta"):
        probe = build()
    check_same_shapes(probe.state_dict(), state_dict, what)


def check_same_shapes(expected: dict[str, Any], state_dict: dict[str, Any], what: str) -> None:
    """Refuse ``state_dict`` unless it has exactly the tensor names and shapes of ``expected``
    (one line: ``what`` and the first differences)."""
    bad = next((k for k, v in state_dict.items() if not isinstance(v, torch.Tensor)), None)
    if bad is not None:
        raise FlatplayError(f"{what} (entry {bad!r} is not a tensor)")
    expected = {k: tuple(v.shape) for k, v in expected.items()}
    got = {k: tuple(v.shape) for k, v in state_dict.items()}
    missing, unexpected = sorted(set(expected) - set(got)), sorted(set(got) - set(expected))
    wrong = [k for k in expected if k in got and expected[k] != got[k]]
    if missing or unexpected or wrong:
        parts = ([f"missing {_few(missing)}"] if missing else []) + ([f"unexpected {_few(unexpected)}"] if unexpected
                                                                    else [])
        parts += [f"{k}: {list(got[k])} in the file, {list(expected[k])} in the network" for k in wrong[:1]]
        raise FlatplayError(f"{what} ({'; '.join(parts)})")


def _few(keys: list[str]) -> str:
    return ", ".join(keys[:3]) + (f" and {len(keys) - 3} more" if len(keys) > 3 else "")


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return (text.splitlines()[0][:160] if text else type(e).__name__)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_normalization(meta: dict[str, Any], channels: int) -> tuple[list[float], list[float]]:
    """``(mean, std)`` from the metadata, with defaults 0 / 1 when it has none (one value per channel)."""
    norm = meta.get("normalization") or {"mean": [0.0] * channels, "std": [1.0] * channels}
    mean, std = list(map(float, norm["mean"])), list(map(float, norm["std"]))
    if any(s <= 0 for s in std):
        raise ConfigError(f"normalization: std must be positive, got {std}")
    if len(mean) != channels or len(std) != channels:
        raise ConfigError(f"normalization: expected {channels} mean and std values (one per input channel), "
                          f"got {len(mean)} and {len(std)}")
    return mean, std
