"""Short mode: ``FLATPLAY_SHORT=1`` turns every documented command into a quick smoke run (issue 16).

The test of the documented commands (tests/test_documented_commands.py) runs every command of the
README and docs/ in a fresh copy of the repository with ``FLATPLAY_SHORT=1``. Each command's config
loader calls :func:`apply` once with its parsed config, and the rows of :data:`OVERRIDES` for that
command shrink what takes time; nothing else in the code knows about short mode. A key a config does
not have is left alone, and a value already smaller stays. The commands that change are told on
stderr, so a short run is never mistaken for a real one:

=========  ===============================  =======================================================
command    key                              in short mode
=========  ===============================  =======================================================
plan       run.max_steps                    at most 3 env steps
plan       planner.horizon                  at most 4
plan       planner.n_trajectories           at most 16
plan       planner.n_inner_iterations       at most 1
plan       planner.elites_size              at most 4
plan       seeds (``--seeds``)              the first 2 seeds
compare    samples.n_random / n_true        at most 16 / 8
compare    samples.n_rollouts / steps       at most 2 rollouts of 4 steps
compare    resolution.sizes                 the first 2 grid sizes
compare    bootstrap.n                      at most 20 resamples
sweep      seeds                            the first seed
sweep      axes[].values                    the first 2 values of every axis
sweep      search.count                     at most 2 samples (random / quasi search)
train      trainer.max_epochs               at most 1
train      trainer.limit_*_batches          at most 2 batches (train, val, test, predict)
train      data.init_args.random_size       at most 64 random arrangements
train      data.init_args.scrambled_size    at most 64 scrambled digits
train      data.init_args.val_random        at most 32 held-out random arrangements
=========  ===============================  =======================================================

``flatplay demo`` goes through the plan parser, so it gets the plan rows; a sweep's runs are plan
runs, so they get both the sweep and the plan rows; the study scripts (scripts/*_study.sh) call
train, compare and sweep and are shortened through them.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Mapping
from typing import Any, Callable

ENV_VAR = "FLATPLAY_SHORT"

Rule = Callable[[Any], Any]


def at_most(n: int) -> Rule:
    """A number becomes ``min(value, n)``; None and non-numbers stay."""

    def rule(value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return value
        return min(value, n)

    rule.__doc__ = f"at most {n}"
    return rule


_SEEDS = re.compile(r"^\s*\d+(\s*-\s*\d+)?(\s*,\s*\d+(\s*-\s*\d+)?)*\s*$")


def first(n: int) -> Rule:
    """A list keeps its first ``n`` items; a seed text such as ``0-9`` or ``1,4,7`` its first ``n``
    seeds (``"0,1"``); None and anything else stay."""

    def rule(value: Any) -> Any:
        if isinstance(value, (list, tuple)):
            return type(value)(value[:n])
        if isinstance(value, str) and _SEEDS.match(value):
            seeds: list[int] = []
            for part in value.split(","):
                lo, _, hi = part.strip().partition("-")
                seeds.extend(range(int(lo), int(hi or lo) + 1)[: n - len(seeds)])
                if len(seeds) >= n:
                    break
            return ",".join(map(str, seeds))
        return value

    rule.__doc__ = f"the first {n}"
    return rule


def batches(n: int) -> Rule:
    """A Lightning ``limit_*_batches`` value: at most ``n`` batches (an int is capped; None or a
    fraction of the epoch becomes ``n``)."""

    def rule(value: Any) -> Any:
        if isinstance(value, bool):
            return value
        if isinstance(value, int):
            return min(value, n)
        if value is None or isinstance(value, float):
            return n
        return value

    rule.__doc__ = f"at most {n} batches"
    return rule


# command -> dotted key ("name[]" walks every item of a list) -> rule; the table of the module docstring
OVERRIDES: dict[str, dict[str, Rule]] = {
    "plan": {
        "run.max_steps": at_most(3),
        "planner.horizon": at_most(4),
        "planner.n_trajectories": at_most(16),
        "planner.n_inner_iterations": at_most(1),
        "planner.elites_size": at_most(4),
        "seeds": first(2),
    },
    "compare": {
        "samples.n_random": at_most(16),
        "samples.n_true": at_most(8),
        "samples.n_rollouts": at_most(2),
        "samples.rollout_steps": at_most(4),
        "resolution.sizes": first(2),
        "bootstrap.n": at_most(20),
    },
    "sweep": {
        "seeds": first(1),
        "axes[].values": first(2),
        "search.count": at_most(2),
    },
    "train": {
        "trainer.max_epochs": at_most(1),
        "trainer.limit_train_batches": batches(2),
        "trainer.limit_val_batches": batches(2),
        "trainer.limit_test_batches": batches(2),
        "trainer.limit_predict_batches": batches(2),
        "data.init_args.random_size": at_most(64),
        "data.init_args.scrambled_size": at_most(64),
        "data.init_args.val_random": at_most(32),
    },
}


def enabled(environ: Mapping[str, str] | None = None) -> bool:
    """Whether short mode is on: ``FLATPLAY_SHORT`` set to anything but empty, ``0`` or ``false``."""
    value = (os.environ if environ is None else environ).get(ENV_VAR, "")
    return value.strip().lower() not in ("", "0", "false", "no")


def apply(command: str, config: Any, environ: Mapping[str, str] | None = None, quiet: bool = False) -> list[str]:
    """In short mode, shrink ``config`` (a nested mapping, jsonargparse Namespace or mutable
    dataclass, changed in place) by the rows of :data:`OVERRIDES` for ``command``; return the changes
    as ``"key old -> new"`` (and print them on one stderr line unless ``quiet``). Outside short mode
    nothing changes and ``[]`` is returned."""
    if not enabled(environ):
        return []
    changes: list[str] = []
    for key, rule in OVERRIDES[command].items():
        for where, parent, name in _targets(config, key.split(".")):
            old = _get(parent, name)
            new = rule(old)
            if new != old:
                _set(parent, name, new)
                changes.append(f"{where} {_show(old)} -> {_show(new)}")
    if changes and not quiet:
        print(f"flatplay {command}: short mode ({ENV_VAR}): {', '.join(changes)}", file=sys.stderr, flush=True)
    return changes


def _targets(node: Any, parts: list[str], where: str = ""):
    """(dotted name, parent, last key) of every place ``parts`` names under ``node``."""
    head, rest = parts[0], parts[1:]
    each = head.endswith("[]")
    name = head[:-2] if each else head
    if not _has(node, name):
        return
    here = f"{where}.{name}" if where else name
    if not rest and not each:
        yield here, node, name
        return
    child = _get(node, name)
    items = list(enumerate(child)) if each and isinstance(child, (list, tuple)) else [] if each else [(None, child)]
    for i, item in items:
        label = here if i is None else f"{here}[{i}]"
        if rest:
            yield from _targets(item, rest, label)


def _has(node: Any, name: str) -> bool:
    if node is None:
        return False
    if isinstance(node, Mapping) or _is_namespace(node):
        return name in node
    return hasattr(node, name) and not callable(getattr(node, name))


def _get(node: Any, name: str) -> Any:
    return node[name] if isinstance(node, Mapping) or _is_namespace(node) else getattr(node, name)


def _set(node: Any, name: str, value: Any) -> None:
    if isinstance(node, Mapping) or _is_namespace(node):
        node[name] = value
    else:
        setattr(node, name, value)


def _is_namespace(node: Any) -> bool:
    """A jsonargparse Namespace (item access by key; attribute access would find its methods, e.g.
    ``values``)."""
    return type(node).__name__ == "Namespace" and hasattr(node, "__contains__") and hasattr(node, "__setitem__")


def _show(value: Any) -> str:
    if isinstance(value, (list, tuple)) and len(value) > 4:
        return f"[{len(value)} items]"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
