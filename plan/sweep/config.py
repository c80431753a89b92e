"""The sweep configuration: typed dataclasses that jsonargparse reads (``configs/sweep/*.yaml``).

Layout of a sweep YAML file::

    base: configs/plan/tangram_closeness_house.yaml  # the plan config every run starts from
    overrides: {run.max_steps: 60}                   # dotted plan keys set in every run (not in ids)
    axes:                                            # what varies (Section 3.3's grid search)
      - {key: planner.horizon, values: [4, 8, 16]}
      - {key: planner.init_std, low: 0.3, high: 1.0}             # a range (random / quasi only)
      - name: aggregation                                         # a linked axis: one value sets
        values:                                                   # several keys at once
          - {label: sum-gamma, planner.cost_along_trajectory: sum-gamma, planner.discount_factor: 0.9}
    search: {kind: grid}                             # grid | random | quasi (count, seed)
    seeds: 0-4                                       # as `flatplay plan --seeds`
    metrics: [reached, first_reached_step, reward]   # keys of a run's summary.json (see METRICS)
    best: [{metric: reached}, {metric: first_reached_step, mode: min}]
    resources: {cpus: 1, gpus: 0}                    # per run (Ray requests these)
    executor: local                                  # local | ray; --address, --workers, --max_retries
    wandb: {mode: offline, project: flatplay}        # optional: every run tracked, grouped by sweep

Every key also works on the command line as ``--dotted.key VALUE``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal, Optional, Union

from flatplay.errors import ConfigError, check
from plan.cli import parse_seeds

MAX_RUNS = 100_000  # (settings x seeds) of one sweep, checked before a setting is drawn (as plan.cli.MAX_SEEDS)

# metric name -> dotted path into summary.json. Any other dotted path whose first part is one of
# SUMMARY_ROOTS also works (e.g. terms.closeness, judge.verdict: whatever a judge writes).
METRICS: dict[str, str] = {
    "reached": "closeness_reached",
    "first_reached_step": "first_reached_step",
    "reward": "reward",
    "steps": "steps",
    "top_class": "top_class",
    "top_prob": "top_prob",
    "entropy": "entropy",
    "rair": "rair",
    "evaluations": "evaluations",
    "unique_evaluations": "unique_evaluations",
    "planning_seconds": "planning_seconds",
    "judge": "judge",
}
SUMMARY_ROOTS = ("steps", "reward", "terms", "weights", "top_class", "top_prob", "entropy", "rair",
                 "closeness_reached", "first_reached_step", "evaluations", "unique_evaluations",
                 "seconds", "planning_seconds", "judge")
# plan keys a sweep sets itself
RESERVED_KEYS = ("run.seed",)


@dataclass
class Axis:
    """One dimension of the sweep.

    ``key`` + ``values``: a dotted plan key and its values. ``key`` + ``low``/``high``: a range
    sampled by ``search.kind`` random/quasi (``log`` scale, ``integer`` rounding). No ``key``:
    a linked axis whose values are mappings of dotted keys (with an optional ``label``).
    ``name`` is the axis's name in setting ids and plots (default: the key's last part).
    """

    key: Optional[str] = None
    values: Optional[list[Any]] = None
    name: Optional[str] = None
    low: Optional[float] = None
    high: Optional[float] = None
    log: bool = False
    integer: bool = False

    @property
    def label(self) -> str:
        return self.name or (self.key.rsplit(".", 1)[-1] if self.key else "axis")

    @property
    def is_range(self) -> bool:
        return self.values is None


@dataclass
class Search:
    """How settings are drawn from the axes: the full ``grid``, or ``count`` ``random`` (uniform)
    or ``quasi``-random (scrambled Halton) samples with ``seed``."""

    kind: Literal["grid", "random", "quasi"] = "grid"
    count: int = 0
    seed: int = 0


@dataclass
class Resources:
    """What one run needs: CPUs (threads it may use; Ray reserves them) and a GPU fraction
    (0 < gpus < 1 shares one GPU, a whole number takes that many; Ray only)."""

    cpus: float = 1.0
    gpus: float = 0.0


@dataclass
class RankKey:
    """One key of the ranking that picks the best setting: a metric's mean, higher (``max``) or
    lower (``min``) is better; later keys break ties."""

    metric: str
    mode: Literal["max", "min"] = "max"


@dataclass
class Bootstrap:
    """Percentile bootstrap over seeds for every mean in summary.csv / summary.md."""

    n: int = 1000
    level: float = 0.95
    seed: int = 0


@dataclass
class SweepConfig:
    base: str
    axes: list[Axis] = field(default_factory=list)
    overrides: dict[str, Any] = field(default_factory=dict)
    search: Search = field(default_factory=Search)
    seeds: Union[int, str, list[int]] = "0"
    metrics: list[str] = field(default_factory=lambda: ["reached", "first_reached_step", "reward"])
    best: list[RankKey] = field(default_factory=list)
    resources: Resources = field(default_factory=Resources)
    bootstrap: Bootstrap = field(default_factory=Bootstrap)
    title: str = ""
    wandb: Optional[Any] = None     # plan.tracking's wandb section (a mapping or a mode); None: off

    def seed_list(self) -> list[int]:
        if isinstance(self.seeds, list):
            text = ",".join(str(s) for s in self.seeds)
        else:
            text = str(self.seeds)
        try:
            seeds = parse_seeds(text)
        except ConfigError:
            raise ConfigError(f"seeds must look like 0-9, 1,4,7 or a list of distinct seeds, got {self.seeds!r}") from None
        return seeds or []

    def ranking(self) -> list[RankKey]:
        """The configured ranking, or: the first metric up, then steps to reach down, then reward up."""
        if self.best:
            return list(self.best)
        keys = [RankKey(self.metrics[0], "max")]
        for name, mode in (("first_reached_step", "min"), ("reward", "max")):
            if name in self.metrics and all(k.metric != name for k in keys):
                keys.append(RankKey(name, mode))
        return keys


def metric_path(name: str) -> str:
    """The dotted summary.json path of metric ``name`` (an alias of METRICS or a dotted path)."""
    return METRICS.get(name, name)


def validate(cfg: SweepConfig) -> None:
    """Refuse a sweep that cannot run, with one sentence naming the parameter (plan keys are
    checked later, setting by setting, by the plan parser: :func:`plan.sweep.settings.check_settings`)."""
    check(bool(cfg.base), "base (the plan config every run starts from) is required")
    names = []
    for i, axis in enumerate(cfg.axes):
        where = f"axes[{i}]" + (f" ({axis.key})" if axis.key else (f" ({axis.name})" if axis.name else ""))
        if axis.values is not None:
            check(len(axis.values) > 0, f"{where}: values is empty; give at least one value")
            check(axis.low is None and axis.high is None, f"{where}: give either values or low/high, not both")
            if axis.key is None:
                check(all(isinstance(v, dict) and v for v in axis.values),
                      f"{where}: an axis without key needs mappings of dotted plan keys as values")
                check(axis.name is not None, f"{where}: a linked axis (values are mappings) needs a name")
            else:
                check(not any(isinstance(v, dict) for v in axis.values),
                      f"{where}: values of an axis with a key must not be mappings (drop key for a linked axis)")
            labels = [value_label(axis, v) for v in axis.values]
            dup = next((v for v in labels if labels.count(v) > 1), None)
            check(dup is None, f"{where}: value {dup} appears twice")
        else:
            check(axis.key is not None, f"axes[{i}]: needs a key with values or low/high")
            check(axis.low is not None and axis.high is not None,
                  f"{where}: values is empty; give values or a range low/high")
            check(axis.high > axis.low, f"{where}: high must be > low={axis.low}, got {axis.high}")
            check(not axis.log or axis.low > 0, f"{where}: log scale needs low > 0, got {axis.low}")
            check(cfg.search.kind != "grid", f"{where}: a range low/high needs search.kind random or quasi, not grid")
        for key in axis_keys(axis):
            check(key not in RESERVED_KEYS, f"{where}: {key} is set by seeds; remove it from the axes")
        names.append(axis.label)
    dup = next((n for n in names if names.count(n) > 1), None)
    check(dup is None, f"axes: two axes are named {dup!r}; give one a name")
    for key in cfg.overrides:
        check(key not in RESERVED_KEYS, f"overrides: {key} is set by seeds; remove it")
    if cfg.search.kind == "grid":
        check(cfg.search.count == 0, f"search.count is for random/quasi search, got {cfg.search.count} with grid")
        settings = math.prod(len(a.values or ()) for a in cfg.axes)
    else:
        check(cfg.search.count >= 1, f"search.count must be >= 1 for {cfg.search.kind} search, got {cfg.search.count}")
        check(bool(cfg.axes), f"search.kind {cfg.search.kind} needs at least one axis")
        settings = cfg.search.count
    check(bool(cfg.seed_list()), "seeds: give at least one seed")
    n_runs = settings * len(cfg.seed_list())  # sized before anything is drawn
    check(n_runs <= MAX_RUNS, f"the sweep names {n_runs} runs ({settings} settings x {len(cfg.seed_list())} seeds), "
                              f"more than the {MAX_RUNS} one sweep may run; lower search.count, the axes or the seeds")
    check(bool(cfg.metrics), "metrics: give at least one metric (e.g. reached)")
    for name in cfg.metrics:
        root = metric_path(name).split(".", 1)[0]
        check(root in SUMMARY_ROOTS,
              f"metrics: {name!r} is not a metric; use one of {sorted(METRICS)} or a dotted summary.json "
              f"key under {list(SUMMARY_ROOTS)}")
    dup = next((n for n in cfg.metrics if cfg.metrics.count(n) > 1), None)
    check(dup is None, f"metrics: {dup!r} appears twice")
    for key in cfg.best:
        check(key.metric in cfg.metrics, f"best: metric {key.metric!r} is not in metrics {cfg.metrics}")
    r = cfg.resources
    check(math.isfinite(r.cpus) and r.cpus > 0, f"resources.cpus must be > 0, got {r.cpus}")
    check(math.isfinite(r.gpus) and r.gpus >= 0, f"resources.gpus must be >= 0, got {r.gpus}")
    check(r.gpus <= 1 or float(r.gpus).is_integer(),
          f"resources.gpus must be a fraction <= 1 or a whole number of GPUs, got {r.gpus}")
    check(cfg.bootstrap.n >= 0, f"bootstrap.n must be >= 0, got {cfg.bootstrap.n}")
    check(0 < cfg.bootstrap.level < 1, f"bootstrap.level must be in (0, 1), got {cfg.bootstrap.level}")


def axis_keys(axis: Axis) -> list[str]:
    """The dotted plan keys an axis sets."""
    if axis.key is not None:
        return [axis.key]
    keys: list[str] = []
    for v in axis.values or []:
        keys += [k for k in v if k != "label" and k not in keys]
    return keys


def value_label(axis: Axis, value: Any) -> str:
    """How a value of ``axis`` reads in setting ids, tables and plots."""
    if isinstance(value, dict):
        if "label" in value:
            return format_value(value["label"])
        return "+".join(f"{k.rsplit('.', 1)[-1]}={format_value(v)}" for k, v in value.items())
    return format_value(value)


def format_value(value: Any) -> str:
    """Short stable text of a plain value: 0.6, 8, true, best, null, [1, 2]."""
    import json

    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (int, str)):
        return str(value)
    return json.dumps(value, separators=(",", ":"))


def to_dict(cfg: SweepConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)
