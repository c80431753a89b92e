"""The plan configuration: typed dataclasses that jsonargparse reads (docs/INTERFACES.md "Planner"),
and the table of reward terms.

Layout of a plan YAML file::

    env:     {name: shapegrid, params: {...}}                 # flatplay.envs.make_core(name, **params)
    reward:  {semantics: {...}, regularity: {...}, closeness: {...}}  # one entry per row of TERMS
    planner: {horizon: 16, n_trajectories: 128, ...}          # Tables B.1 / B.2
    run:     {max_steps: 100, seed: 0, reward_threshold: null, ...}

``env.name`` is any name in the env table (:func:`flatplay.envs.env_names`); it is validated by
:func:`flatplay.envs.make_core` alone.

Reward terms: :data:`TERMS` maps a term's name (its key under ``reward:``) to its config dataclass
and its builder; :class:`RewardConfig` is made from this table, so one row adds a term to the
config, the command line, validation and free play. A term's ``weight`` is a constant (lambda of
(2.29)) unless it has a ``schedule``: a linear ramp from ``start`` to ``end`` over the steps
``[ramp_start, ramp_end]``, or piecewise-constant ``values`` that change at the ``milestones`` (the
thesis's future-work idea of raising the RaIR weight over time, Chapter 4). A term with weight 0
and no schedule is off.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import typing
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Optional, Union

from flatplay.errors import ConfigError, check
from flatplay.rewards.closeness import Closeness
from flatplay.rewards.regularity import Regularity
from flatplay.rewards.semantics import SemanticsReward
from flatplay.scorers import load_scorer
from flatplay.scorers.fits import check_scorer_fits  # the fit check plan and compare share
from plan.tracking import WandbConfig


@dataclass
class Schedule:
    """A weight that changes with the env step t."""

    kind: Literal["linear", "steps"] = "linear"
    start: float = 0.0
    end: float = 1.0
    ramp_start: int = 0
    ramp_end: int = 100
    milestones: list[int] = field(default_factory=list)
    values: list[float] = field(default_factory=list)

    def __post_init__(self):
        if self.kind == "linear":
            check(self.ramp_end > self.ramp_start,
                  f"schedule.ramp_end must be > ramp_start={self.ramp_start}, got {self.ramp_end}")
        else:
            check(len(self.values) == len(self.milestones) + 1,
                  f"schedule.values needs len(milestones) + 1 = {len(self.milestones) + 1} entries, "
                  f"got {len(self.values)}")
            check(list(self.milestones) == sorted(self.milestones), "schedule.milestones must be increasing")

    def at(self, t: int) -> float:
        if self.kind == "linear":
            frac = min(max((t - self.ramp_start) / (self.ramp_end - self.ramp_start), 0.0), 1.0)
            return self.start + frac * (self.end - self.start)
        return float(self.values[sum(1 for m in self.milestones if t >= m)])


@dataclass
class TermConfig:
    """Shared by every reward term: its weight (lambda) and an optional schedule for it."""

    weight: float = 0.0
    schedule: Optional[Schedule] = None

    @property
    def enabled(self) -> bool:
        return self.schedule is not None or self.weight != 0.0

    def check(self, where: str) -> None:
        """Refuse settings that cannot run (only called for an enabled term); ``where`` is its
        dotted name, e.g. ``reward.semantics``."""

    def ends_episode(self) -> bool:
        """Whether the episode stops once the term's ``reached(state)`` holds."""
        return False


@dataclass
class SemanticsConfig(TermConfig):
    """The semantics-entropy reward (2.22)-(2.24) of any ``load_scorer`` spec (Table C.1).

    ``scorer`` and the loader options ``device`` (cpu, cuda, cuda:N), ``precision``, ``batch_size``
    (or ``auto``: chosen for the device) and ``compile`` (torch.compile) go to ``load_scorer``;
    ``categories``/``prefix``/``suffix`` and ``params`` (alpha_l, beta_i, tau, baseline, ...) go to
    :class:`flatplay.rewards.SemanticsReward`. An ``ensemble:SPEC,SPEC`` scorer is a classifier whose
    logits are the log of its members' mean belief: give it ``params: {tau: 1.0}``.
    """

    scorer: Optional[str] = None
    categories: Optional[list[str]] = None
    prefix: str = ""
    suffix: str = ""
    device: str = "cpu"
    precision: str = "fp32"
    batch_size: Union[int, Literal["auto"]] = 256
    compile: bool = False
    params: dict[str, Any] = field(default_factory=dict)

    def check(self, where: str) -> None:
        check(bool(self.scorer), f"{where}.scorer is required when its weight is non-zero")


@dataclass
class RegularityConfig(TermConfig):
    """RaIR (2.25)-(2.28), Table C.2; ``params`` go to :class:`flatplay.rewards.Regularity`."""

    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class ClosenessConfig(TermConfig):
    """Closeness to a target figure (3.1), Table C.3."""

    target: Optional[str] = None
    kind: Literal["sparse", "dense"] = "sparse"
    epsilon: float = 0.051
    stop_when_reached: bool = True

    def check(self, where: str) -> None:
        check(bool(self.target), f"{where}.target (a figure name) is required when its weight is non-zero")
        check(self.epsilon > 0, f"{where}.epsilon must be > 0, got {self.epsilon}")

    def ends_episode(self) -> bool:
        return self.stop_when_reached


# --- building the terms -----------------------------------------------------------------------------
@dataclass
class BuildContext:
    """What a term builder gets besides its config: the env core and its table name, and ``models``,
    loaded scorers by loader arguments, shared between the builds of one command (e.g. its seeds)."""

    core: Any
    env_name: str
    models: dict[tuple, Any] = field(default_factory=dict)


def build_semantics(cfg: SemanticsConfig, ctx: BuildContext) -> SemanticsReward:
    key = (cfg.scorer, cfg.device, cfg.precision, cfg.batch_size, cfg.compile)
    if key not in ctx.models:
        ctx.models[key] = load_scorer(cfg.scorer, device=cfg.device, precision=cfg.precision,
                                      batch_size=cfg.batch_size, compile=cfg.compile)
    scorer = ctx.models[key]
    check_scorer_fits(scorer, ctx.core, ctx.env_name)
    return SemanticsReward(scorer, categories=cfg.categories, prefix=cfg.prefix, suffix=cfg.suffix, **cfg.params)


def build_regularity(cfg: RegularityConfig, ctx: BuildContext) -> Regularity:
    return Regularity(ctx.core, **cfg.params)


def build_closeness(cfg: ClosenessConfig, ctx: BuildContext) -> Closeness:
    """The target is a named creation of the env (``core.creation_state``: Tangram's figures); an
    env without closeness points or named creations refuses it."""
    return Closeness(ctx.core, cfg.target, kind=cfg.kind, epsilon=cfg.epsilon)


@dataclass(frozen=True)
class TermSpec:
    """One row of :data:`TERMS`.

    ``config``: the dataclass under ``reward.<name>`` (a :class:`TermConfig`); ``build(config,
    BuildContext) -> term`` (the reward-term protocol of :mod:`flatplay.rewards.total`); ``params_of``:
    the class that the config's free-form ``params`` go to as keyword arguments (unknown keys are
    refused against its constructor), minus ``given``, the arguments the builder passes itself.
    """

    config: type
    build: Callable[[Any, BuildContext], Any]
    params_of: Optional[type] = None
    given: tuple[str, ...] = ()


# The reward terms (2.29): name -> config dataclass -> builder. One row adds a term.
TERMS: dict[str, TermSpec] = {
    "semantics": TermSpec(SemanticsConfig, build_semantics, SemanticsReward,
                          given=("scorer", "categories", "prefix", "suffix")),
    "regularity": TermSpec(RegularityConfig, build_regularity, Regularity, given=("core",)),
    "closeness": TermSpec(ClosenessConfig, build_closeness),
}



def _reward_config() -> type:
    """The dataclass of the ``reward:`` section: one field per row of :data:`TERMS`, in order."""
    cls = dataclasses.make_dataclass(
        "RewardConfig", [(name, spec.config, field(default_factory=spec.config)) for name, spec in TERMS.items()],
        namespace={"__doc__": "One entry per reward term of :data:`TERMS` (its weight, schedule and settings)."})
    cls.__module__ = __name__
    return cls


RewardConfig = _reward_config()


def register_term(name: str, config: type, build: Callable[[Any, BuildContext], Any],
                  params_of: Optional[type] = None, given: tuple[str, ...] = ()) -> None:
    """Add a reward term defined outside the package: one call, e.g.
    ``register_term("novelty", NoveltyConfig, build_novelty)``.

    ``config`` is a :class:`TermConfig` dataclass (the term's settings under ``reward.<name>``),
    ``build(config, BuildContext) -> term`` makes the term (the protocol of
    :mod:`flatplay.rewards.total`); ``params_of``/``given`` as in :class:`TermSpec`. The row joins
    :data:`TERMS` and :class:`RewardConfig` is rebuilt from it, so the term is in the YAML, the
    dotted overrides (``--reward.novelty.weight 0.5``), validation, config.yaml and free play from
    then on (register before parsing a config). Run directories written before the registration
    resume unchanged as long as the new term keeps its defaults.
    """
    global RewardConfig
    check(isinstance(name, str) and name.isidentifier(), f"register_term: name must be an identifier, got {name!r}")
    check(name not in TERMS, f"register_term: reward term {name!r} is already registered")
    check(isinstance(config, type) and issubclass(config, TermConfig) and dataclasses.is_dataclass(config),
          f"register_term: config of {name!r} must be a dataclass subclass of plan.config.TermConfig")
    check(callable(build), f"register_term: build of {name!r} must be callable")
    TERMS[name] = TermSpec(config, build, params_of, tuple(given))
    RewardConfig = _reward_config()


def check_params(where: str, params: dict[str, Any], cls: type, given: tuple[str, ...] = ()) -> None:
    """Refuse a key of free-form ``params`` that ``cls``'s constructor does not take (typos)."""
    if not isinstance(params, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(params).__name__}")
    signature = inspect.signature(cls.__init__).parameters
    known = [n for n, p in signature.items() if n != "self" and n not in given
             and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    for key in params:
        if key not in known:
            raise ConfigError(f"{where}.{key} is not a parameter of {cls.__name__} (known: {', '.join(known)})")


def build_terms(cfg: PlanConfig, core: Any,
                models: dict[tuple, Any] | None = None) -> dict[str, tuple[Any, TermConfig]]:
    """``{name: (term, its TermConfig)}`` of every enabled term, in :data:`TERMS` order."""
    ctx = BuildContext(core, cfg.env.name, {} if models is None else models)
    out = {}
    for name, spec in TERMS.items():
        term_cfg = getattr(cfg.reward, name)
        if term_cfg.enabled:
            out[name] = (spec.build(term_cfg, ctx), term_cfg)
    return out


# --- the rest of the config -------------------------------------------------------------------------
@dataclass
class EnvConfig:
    name: str = "shapegrid"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class PlannerConfig:
    """iCEM parameters, Table B.1 best values and Table B.2 defaults (see :class:`plan.icem.ICEM`)."""

    horizon: int = 16
    n_trajectories: int = 128
    n_inner_iterations: int = 3
    init_std: float = 0.6
    elites_size: int = 20
    cost_along_trajectory: Literal["sum", "sum-gamma", "best", "best-l", "last", "last-l"] = "sum"
    window: int = 1
    discount_factor: float = 1.0
    factor_decrease_num: float = 1.0
    alpha: float = 0.1
    keep_previous_elites: bool = True
    shift_elites_over_time: bool = True
    fraction_elites_reused: float = 0.3
    use_mean_actions: bool = True
    noise_beta: float = 1.0


@dataclass
class RunConfig:
    """How long to play and what to keep.

    ``cache``: keep the reward of every scored state (by ``core.key``) across env steps.
    ``animation_frames``: at most this many frames in animation.gif (evenly spaced).
    ``wandb``: the experiment-tracking setting (:class:`plan.tracking.WandbConfig`, default disabled);
    it changes what is logged, never the run, so ``--resume`` does not compare it.
    ``judge``: put the independent judge's verdict on the final state into summary.json
    (:func:`flatplay.judges.summary_verdict`; envs without a judge get null); what is reported, not
    what is played, so ``--resume`` does not compare it either.
    """

    max_steps: int = 100
    seed: int = 0
    reward_threshold: Optional[float] = None
    cache: bool = False
    animation_frames: int = 200
    animation_fps: int = 10
    wandb: WandbConfig = field(default_factory=WandbConfig)  # logging only (plan.tracking)
    judge: bool = True  # summary.json["judge"] (reporting only, flatplay.judges)


@dataclass
class PlanConfig:
    env: EnvConfig = field(default_factory=EnvConfig)
    reward: RewardConfig = field(default_factory=lambda: RewardConfig())  # the table's latest (register_term)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    run: RunConfig = field(default_factory=RunConfig)


def validate(cfg: PlanConfig) -> None:
    """Refuse a config that cannot run, with one sentence naming the parameter (the env name and
    its parameters are checked by ``make_core`` when the core is built)."""
    check(any(getattr(cfg.reward, name).enabled for name in TERMS),
          f"reward: at least one of {', '.join(TERMS)} needs a non-zero weight")
    for name, spec in TERMS.items():
        term_cfg = getattr(cfg.reward, name)
        check(math.isfinite(term_cfg.weight), f"reward.{name}.weight must be a finite number, got {term_cfg.weight}")
        # (2.29) adds the terms with lambda >= 0: a negative weight would silently turn the term around
        check(term_cfg.weight >= 0, f"reward.{name}.weight must be >= 0, got {term_cfg.weight} (a negative weight "
                                    f"turns the term around: the planner would seek what the term penalizes)")
        sched = term_cfg.schedule
        if sched is not None:
            lowest = min([sched.start, sched.end] if sched.kind == "linear" else list(sched.values))
            check(lowest >= 0, f"reward.{name}.schedule must stay >= 0, got {lowest} (a negative weight turns "
                               f"the term around)")
        if spec.params_of is not None:
            check_params(f"reward.{name}.params", term_cfg.params, spec.params_of, spec.given)
        if term_cfg.enabled:
            term_cfg.check(f"reward.{name}")
    run = cfg.run
    check(run.max_steps >= 1, f"run.max_steps must be >= 1, got {run.max_steps}")
    check(run.seed >= 0, f"run.seed must be >= 0, got {run.seed}")
    check(run.animation_frames >= 1, f"run.animation_frames must be >= 1, got {run.animation_frames}")
    check(run.animation_fps >= 1, f"run.animation_fps must be >= 1 (frames per second), got {run.animation_fps}")
    check(run.reward_threshold is None or not math.isnan(run.reward_threshold),
          "run.reward_threshold must be a number or null, got nan")
    check(isinstance(run.judge, bool), f"run.judge must be true or false, got {run.judge!r}")
    # each planner value on its own first, so that a bad value is blamed, not its neighbour
    for name, (ok, rule) in PLANNER_RULES.items():
        value = getattr(cfg.planner, name)
        check(ok(value), f"planner.{name} must be {rule}, got {value}")
    check(cfg.planner.elites_size <= cfg.planner.n_trajectories,
          f"planner.elites_size must be <= n_trajectories={cfg.planner.n_trajectories}, got {cfg.planner.elites_size}")


# planner value -> (test, the rule in words); the ranges of plan.icem.ICEM, checked one by one
PLANNER_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "horizon": (lambda v: v >= 1, ">= 1"),
    "n_trajectories": (lambda v: v >= 1, ">= 1"),
    "n_inner_iterations": (lambda v: v >= 1, ">= 1"),
    "init_std": (lambda v: v > 0, "> 0"),
    "elites_size": (lambda v: v >= 1, ">= 1"),
    "window": (lambda v: v >= 1, ">= 1"),
    "discount_factor": (lambda v: v > 0, "> 0"),
    "factor_decrease_num": (lambda v: v >= 1, ">= 1"),
    "alpha": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "fraction_elites_reused": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "noise_beta": (lambda v: v >= 0, ">= 0"),
}

# Settings that change what is logged, not what is played: --resume does not compare them (a run
# may be continued with another experiment-tracking setting).
LOGGING_KEYS: tuple[str, ...] = ("run.wandb", "run.judge")


def to_dict(cfg: PlanConfig) -> dict[str, Any]:
    """Plain nested dict of a config (what config.yaml holds)."""
    return dataclasses.asdict(cfg)


def from_dict(data: dict[str, Any]) -> PlanConfig:
    """Build a :class:`PlanConfig` from nested plain data (e.g. a saved config.yaml), strictly."""
    return _build(PlanConfig, data, "")


def _nested(cls: type, name: str) -> Optional[type]:
    """The dataclass type of field ``name`` of ``cls`` (also inside ``Optional``), else None."""
    hint = typing.get_type_hints(cls)[name]
    candidates = [a for a in typing.get_args(hint) if a is not type(None)] if typing.get_origin(hint) else [hint]
    return next((c for c in candidates if dataclasses.is_dataclass(c)), None)


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where or 'config'} must be a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where + '.' if where else ''}{unknown[0]} is not a known parameter")
    kwargs = {}
    for name, value in data.items():
        sub = _nested(cls, name)
        if sub is not None and value is not None:
            value = _build(sub, value, f"{where + '.' if where else ''}{name}")
        kwargs[name] = value
    return cls(**kwargs)
