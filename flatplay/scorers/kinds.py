"""The table of scorer kinds: which loader a spec prefix or a checkpoint's metadata kind uses.

A kind is one row, added with :func:`register_kind` (docs/INTERFACES.md "How to add a scorer kind")::

    register_kind("mykind", architecture=("input_size", "num_classes"),
                  from_checkpoint=load_mykind,      # (state_dict, meta, LoadOptions) -> Scorer
                  from_spec=None,                   # (rest, LoadOptions) -> Scorer, for "mykind:REST" specs
                  prompts=False)                    # True: the scorer takes prompts (CLIP-like)

* ``name`` is the metadata ``"kind"`` of its checkpoints and, with ``from_spec``, the spec prefix
  ``name:`` (``openclip:MODEL:TAG``);
* ``architecture`` names the keys its metadata ``"architecture"`` must have (checked by
  :func:`flatplay.scorers.checkpoint.validate_meta`, the one reader of metadata);
* ``from_checkpoint`` builds a scorer from a checkpoint's weights (``dict[str, torch.Tensor]``
  on the CPU) and its validated metadata;
* ``prompts=False`` marks a classifier with fixed classes: :func:`flatplay.scorers.load_scorer`
  then refuses ``prefix``/``suffix`` and ``categories`` other than the checkpoint's own before the
  loader runs, so a loader only honours ``device``, ``precision`` and ``batch_size``;
* ``limits`` bounds the sizes in ``"architecture"`` (``{"input_size": (6, 512)}``; a dotted key
  reaches into nested settings, ``"model_cfg.vision_cfg.width"``): every read checks them before a
  loader builds a network, so a file claiming an absurd size is refused with one line naming the key
  and the limit instead of allocating what it claims. A required key must be within its limits; an
  optional nested key only when present (a list of integers, e.g. ResNet layers, element by element).

The table imports none of its entries: the two kinds that ship (``flatnet``, ``openclip``) register
into it with the same call from :mod:`flatplay.scorers.shipped` (which ``flatplay.scorers`` imports,
so they are there before anything is loaded). :data:`PRECISIONS` is the one map of precision names
to torch dtypes.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from flatplay.errors import ConfigError, FlatplayError

# precision name -> torch dtype name (one map for every kind, the score CLI and training)
PRECISIONS: dict[str, str] = {"fp32": "float32", "bf16": "bfloat16", "fp16": "float16"}
RESERVED_PREFIXES = ("builtin",)  # spec prefixes load_scorer handles itself


@dataclasses.dataclass(frozen=True)
class LoadOptions:
    """What :func:`flatplay.scorers.load_scorer` passes to a kind's loader (already checked).

    ``source`` is the spec or file being loaded, for messages. ``categories`` is None or a list of
    names; ``prefix``/``suffix`` are the prompt template (empty for classifier kinds).
    """

    source: str
    device: str = "cpu"
    precision: str = "fp32"
    batch_size: int | str = 256  # or "auto": chosen for the device (flatplay.scorers.device)
    categories: list[str] | None = None
    prefix: str = ""
    suffix: str = ""
    compile: bool = False  # torch.compile the network (flatplay.scorers.device.Runner)


@dataclasses.dataclass(frozen=True)
class ScorerKind:
    """One row of the kinds table (see the module docstring)."""

    name: str
    architecture: tuple[str, ...]
    from_checkpoint: Callable[[dict[str, Any], dict[str, Any], LoadOptions], Any] | None = None
    from_spec: Callable[[str, LoadOptions], Any] | None = None
    prompts: bool = False
    limits: tuple[tuple[str, int, int], ...] = ()  # (dotted architecture key, lowest, highest)


_TABLE: dict[str, ScorerKind] = {}


def register_kind(name: str, *, architecture: tuple[str, ...] | list[str],
                  from_checkpoint: Callable[[dict[str, Any], dict[str, Any], LoadOptions], Any] | None = None,
                  from_spec: Callable[[str, LoadOptions], Any] | None = None,
                  prompts: bool = False, limits: dict[str, tuple[int, int]] | None = None) -> ScorerKind:
    """Add the scorer kind ``name`` to the table; returns its row.

    Registering the same row again is a no-op; a different row under a taken name is refused.
    """
    if not (isinstance(name, str) and name.isidentifier()):
        raise ConfigError(f"register_kind: name must be an identifier (letters, digits, _), got {name!r}")
    if name in RESERVED_PREFIXES:
        raise ConfigError(f"register_kind: {name!r} is a spec prefix flatplay reserves ({list(RESERVED_PREFIXES)})")
    if isinstance(architecture, str) or not all(isinstance(k, str) for k in architecture):
        raise ConfigError(f"register_kind: architecture must be a tuple of key names, got {architecture!r}")
    if from_checkpoint is None and from_spec is None:
        raise ConfigError(f"register_kind: kind {name!r} needs from_checkpoint, from_spec or both")
    for what, fn in (("from_checkpoint", from_checkpoint), ("from_spec", from_spec)):
        if fn is not None and not callable(fn):
            raise ConfigError(f"register_kind: {what} of kind {name!r} must be callable, got {fn!r}")
    bounds = []
    for key, pair in (limits or {}).items():
        ok = isinstance(key, str) and isinstance(pair, (tuple, list)) and len(pair) == 2 and all(
            isinstance(v, int) and not isinstance(v, bool) for v in pair) and pair[0] <= pair[1]
        if not ok:
            raise ConfigError(f"register_kind: limits of kind {name!r} must map keys to (lowest, highest) integers, "
                              f"got {key!r}: {pair!r}")
        bounds.append((key, int(pair[0]), int(pair[1])))
    row = ScorerKind(name, tuple(architecture), from_checkpoint, from_spec, bool(prompts), tuple(bounds))
    if name in _TABLE and _TABLE[name] != row:
        raise ConfigError(f"register_kind: a different scorer kind {name!r} is already registered")
    _TABLE[name] = row
    return row


def kind_names() -> list[str]:
    """The registered kinds, in registration order."""
    return list(_TABLE)


def get_kind(name: str, source: str = "scorer") -> ScorerKind:
    """The row of kind ``name``; a one-line error naming ``source`` when there is none."""
    if name not in _TABLE:
        raise FlatplayError(f"{source}: scorer kind {name!r} is not registered (kinds: {kind_names()}; a kind "
                            "added with flatplay.scorers.register_kind must be registered in this process first)")
    return _TABLE[name]


def spec_kind(spec: str) -> tuple[ScorerKind, str] | None:
    """``(row, rest)`` when ``spec`` is ``NAME:REST`` for a kind with ``from_spec``, else None."""
    name, sep, rest = spec.partition(":")
    row = _TABLE.get(name) if sep else None
    return (row, rest) if row is not None and row.from_spec is not None else None


def spec_prefixes() -> list[str]:
    """Kinds that read ``NAME:REST`` specs."""
    return [k.name for k in _TABLE.values() if k.from_spec is not None]


def check_limits(row: ScorerKind, architecture: dict[str, Any], source: str) -> None:
    """Refuse a size in ``architecture`` outside the limits of ``row`` (one line: the key and the limit)."""
    for key, low, high in row.limits:
        value: Any = architecture
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        required = key in row.architecture
        if value is None and not required:
            continue
        values = value if isinstance(value, list) and not required else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise FlatplayError(f"{source}: metadata architecture.{key} is {_short(value)}; {row.name} scorers "
                                    f"take {'integers' if values is value else 'an integer'} in [{low}, {high}]")


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_precision(precision: str) -> str:
    """``precision`` if it is a key of :data:`PRECISIONS`, else a ConfigError naming it."""
    if precision not in PRECISIONS:
        raise ConfigError(f"precision: expected one of {list(PRECISIONS)}, got {precision!r}")
    return precision


def torch_dtype(precision: str):
    """The torch dtype of ``precision`` (``"fp32"`` -> ``torch.float32``)."""
    import torch  # here, not at the top: the table is read by `flatplay --help` paths without torch

    return getattr(torch, PRECISIONS[check_precision(precision)])
