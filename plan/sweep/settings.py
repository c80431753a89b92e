"""Settings and runs of a sweep: the axes expanded into settings, their ids and the plan argv.

A *setting* is one assignment of values to the axes; a *run* is a (setting, seed) pair and is an
ordinary run directory ``OUT/<setting id>/seed_<k>/`` written by ``flatplay plan`` itself
(``plan.cli.main(argv)`` with ``--config BASE``, dotted overrides, ``--run.seed k``, ``--out``).

Setting ids are readable and stable: ``name=value`` for every axis in the order of the axes, joined
by ``,`` (``cost_along_trajectory=best,horizon=8``); they depend only on the axes and the values, so
adding seeds or reordering nothing else keeps every directory. Characters that do not belong in a
file name become ``_``; an id longer than :data:`MAX_ID` keeps its start and gets a short hash.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flatplay.envs import make_core
from flatplay.errors import ConfigError, check, check_config_file, check_input
from plan.cli import parse
from plan.config import to_dict
from plan.sweep.config import Axis, SweepConfig, axis_keys, format_value, value_label
from plan.tracking import sweep_run_overrides

MAX_ID = 120
_UNSAFE = re.compile(r"[^A-Za-z0-9._=,+\-]")


@dataclass(frozen=True)
class Setting:
    id: str
    values: dict[str, Any]              # axis name -> the value (a mapping for linked axes)
    overrides: dict[str, Any]           # dotted plan key -> value (the axes' keys only)
    labels: dict[str, str] = field(default_factory=dict)  # axis name -> value label


@dataclass(frozen=True)
class Run:
    setting: Setting
    seed: int
    dir: Path

    @property
    def name(self) -> str:
        return f"{self.setting.id}/seed_{self.seed}"


def expand(cfg: SweepConfig) -> list[Setting]:
    """Every setting of the sweep, in a fixed order (grid: the first axis varies slowest)."""
    if not cfg.axes:
        return [Setting("base", {}, {}, {})]
    if cfg.search.kind == "grid":
        combos = list(itertools.product(*[axis.values for axis in cfg.axes]))
    else:
        combos = _samples(cfg)
    settings, seen = [], set()
    for combo in combos:
        s = make_setting(cfg.axes, combo)
        if s.id not in seen:  # random draws from small value lists repeat; keep each setting once
            seen.add(s.id)
            settings.append(s)
    return settings


def make_setting(axes: list[Axis], combo: tuple[Any, ...]) -> Setting:
    values, overrides, labels = {}, {}, {}
    for axis, value in zip(axes, combo):
        values[axis.label] = value
        labels[axis.label] = value_label(axis, value)
        if axis.key is not None:
            overrides[axis.key] = value
        else:
            overrides.update({k: v for k, v in value.items() if k != "label"})
    return Setting(setting_id(labels), values, overrides, labels)


def setting_id(labels: dict[str, str]) -> str:
    text = ",".join(f"{name}={label}" for name, label in labels.items()) or "base"
    text = _UNSAFE.sub("_", text)
    if len(text) > MAX_ID:
        digest = hashlib.sha1(text.encode("utf-8")).hexdigest()[:8]
        text = f"{text[:MAX_ID - 9]}-{digest}"
    return text


def _samples(cfg: SweepConfig) -> list[tuple[Any, ...]]:
    """``search.count`` draws of every axis: uniform (``random``) or scrambled Halton (``quasi``)
    points of the unit cube mapped onto each axis's values or range. Range values are rounded to
    4 significant digits so that the id names the value that runs."""
    import numpy as np

    n, d = cfg.search.count, len(cfg.axes)
    if cfg.search.kind == "random":
        u = np.random.default_rng(cfg.search.seed).random((n, d))
    else:
        from scipy.stats import qmc

        u = qmc.Halton(d=d, scramble=True, seed=cfg.search.seed).random(n)
    combos = []
    for row in u:
        combo = []
        for axis, x in zip(cfg.axes, row):
            if axis.values is not None:
                combo.append(axis.values[min(int(x * len(axis.values)), len(axis.values) - 1)])
                continue
            lo, hi = float(axis.low), float(axis.high)
            v = float(np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo)))) if axis.log else lo + x * (hi - lo)
            combo.append(int(round(v)) if axis.integer else float(f"{v:.4g}"))
        combos.append(tuple(combo))
    return combos


def runs(cfg: SweepConfig, out: Path, settings: list[Setting] | None = None) -> list[Run]:
    """Every (setting, seed) run: settings outer, seeds inner."""
    settings = expand(cfg) if settings is None else settings
    return [Run(s, seed, out / s.id / f"seed_{seed}") for s in settings for seed in cfg.seed_list()]


def override_args(overrides: dict[str, Any]) -> list[str]:
    """Dotted plan overrides as ``flatplay plan`` arguments (non-strings as JSON, which jsonargparse
    reads back as YAML)."""
    args = []
    for key, value in overrides.items():
        args += [f"--{key}", value if isinstance(value, str) else json.dumps(value)]
    return args


def plan_argv(cfg: SweepConfig, setting: Setting, seed: int, out: Path | None = None,
              sweep_name: str = "sweep") -> list[str]:
    """The ``flatplay plan`` arguments of one run (``--resume``: a run directory that holds an
    interrupted run continues it; an empty one starts fresh). Paths are absolute, so that a worker
    in another directory or on another node of a shared file system finds them."""
    argv = ["--config", str(Path(cfg.base).absolute()), *override_args(cfg.overrides), *override_args(setting.overrides),
            "--run.seed", str(seed)]
    if cfg.wandb is not None:  # one wandb run per (setting, seed), grouped by the sweep (plan.tracking)
        argv += sweep_run_overrides(cfg.wandb, sweep=sweep_name, setting_id=setting.id,
                                    setting=setting.overrides, seed=seed)
    if out is not None:
        argv += ["--out", str(Path(out).absolute()), "--resume"]
    return argv


def resolve_settings(cfg: SweepConfig, settings: list[Setting], sweep_name: str = "sweep") -> dict[str, dict[str, Any]]:
    """Every setting's full plan config as plain data (what its runs' config.yaml hold, at the first
    seed). Refuses (one line naming the setting) a setting whose plan config does not parse or
    validate, or whose environment parameters the env core refuses, before any run starts."""
    check_input(cfg.base, "base: plan config", exc=ConfigError)
    data = check_config_file(cfg.base, "base:", holds="env, reward, planner, run")
    sweep_keys = [f.name for f in dataclasses.fields(SweepConfig) if f.name in data]
    check(not sweep_keys, f"base: {cfg.base} is a sweep config (it has {sweep_keys[0] if sweep_keys else ''}:), "
                          f"not a plan config; base must name a plan YAML (configs/plan/*.yaml)")
    seed = cfg.seed_list()[0]
    resolved = {}
    for s in settings:
        try:
            plan_cfg, _ = parse(plan_argv(cfg, s, seed, sweep_name=sweep_name))
            make_core(plan_cfg.env.name, **plan_cfg.env.params)
        except ConfigError as e:
            where = f"setting {s.id}" if s.overrides else "overrides"
            raise ConfigError(f"{where}: {e}") from None
        resolved[s.id] = json.loads(json.dumps(to_dict(plan_cfg)))
    return resolved


__all__ = ["Setting", "Run", "expand", "runs", "plan_argv", "resolve_settings", "format_value", "axis_keys"]
