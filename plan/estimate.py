"""Say what will happen before a free-play run: how long it will take (issue 16, "Say what will happen").

A step of iCEM scores ``sum_i N_i x H`` imagined states (Section 2.4: N_i sequences of horizon H
per inner iteration i), of which only the distinct ones are rendered and scored (identical states
are scored once, :class:`flatplay.rewards.TotalReward`). :func:`estimate` measures the two unknowns
on the run's own pieces, without touching them:

- the states per step and their distinct share: a copy of the planner plans the first step with a
  zero cost while the env core rolls its samples out (the copy's random generator is a copy too, so
  its first iteration draws the very sequences the run will), and ``unique_states`` counts them;
- the seconds per distinct state: ``TotalReward.score`` (render + every term, no cache) timed on a
  batch of those states, doubled until one batch takes :data:`MIN_TIMED_S` (so that a fast model
  on a GPU is timed at a batch size it runs at), then timed again warm (a new batch size's first
  call pays set-up costs the run pays once).

Their product times the steps to play is the estimate. A run whose estimate exceeds
:data:`WARN_S` gets one line before its first step (:func:`warning`): the estimate, and the way
out (the scorer on a GPU, a smaller planner, fewer steps). The estimate is an upper bound with the
score cache on (later steps find many states scored already).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from flatplay.envs.core import unique_states

WARN_S = 600.0       # say something when a command's runs would take longer than this (10 minutes)
MIN_TIMED_S = 0.2    # time batches of at least this long (doubling from FIRST_BATCH states)
FIRST_BATCH = 8
MAX_BATCH = 256


@dataclass(frozen=True)
class Estimate:
    """How long the runs of one command will take.

    ``states_per_step``: imagined states iCEM evaluates per env step; ``distinct_per_step``: how
    many of them are distinct (rendered and scored); ``seconds_per_state``: render + score of one
    distinct state; ``steps``: env steps left to play over all runs."""

    states_per_step: int
    distinct_per_step: int
    seconds_per_state: float
    steps: int

    @property
    def seconds_per_step(self) -> float:
        return self.distinct_per_step * self.seconds_per_state

    @property
    def seconds(self) -> float:
        return self.seconds_per_step * self.steps


def planned_states(planner: Any, core: Any, state: np.ndarray) -> tuple[int, int]:
    """``(states, distinct)`` of one planning step of ``planner`` from ``state``: a deep copy plans
    with a zero cost while the core rolls its samples out; the planner itself is not touched."""
    probe = copy.deepcopy(planner)
    counts = [0, 0]

    def cost(actions: np.ndarray) -> np.ndarray:
        states, _ = core.rollout(state, actions)
        flat = states.reshape(-1, states.shape[-1])
        counts[0] += len(flat)
        counts[1] += len(unique_states(core, flat)[0])
        return np.zeros(actions.shape[:2])

    probe.plan(cost)
    return counts[0], counts[1]


def sample_states(planner: Any, core: Any, state: np.ndarray, n: int) -> np.ndarray:
    """Up to ``n`` distinct imagined states of the first planning step (what the timing scores)."""
    probe = copy.deepcopy(planner)
    actions = probe.sample(probe.population(0), probe.mean, probe.initial_std)
    states, _ = core.rollout(state, actions)
    flat = states.reshape(-1, states.shape[-1])
    return flat[np.sort(unique_states(core, flat)[0])[:n]]


def seconds_per_state(reward: Any, states: np.ndarray) -> float:
    """Wall seconds of ``reward.score`` (render + every term, no cache) per state: one warm-up call on
    one state, then batches doubling from :data:`FIRST_BATCH` until one takes :data:`MIN_TIMED_S`
    (or all of ``states`` / :data:`MAX_BATCH` are used), and that batch once more: the first call at
    a new batch size pays once-per-shape costs (oneDNN primitives on a CPU, cuDNN plans on a GPU)
    that the run pays once, so the faster of the two calls is the one that counts."""
    reward.score(states[:1])
    n = min(FIRST_BATCH, len(states))
    while True:
        seconds = _timed_score(reward, states[:n])
        if seconds >= MIN_TIMED_S or n >= min(len(states), MAX_BATCH):
            return min(seconds, _timed_score(reward, states[:n])) / n
        n = min(2 * n, len(states), MAX_BATCH)


def _timed_score(reward: Any, states: np.ndarray) -> float:
    t0 = time.perf_counter()
    reward.score(states)
    return time.perf_counter() - t0


def estimate(setup: Any, steps: int, state: np.ndarray | None = None) -> Estimate:
    """The estimate for ``steps`` env steps of ``setup`` (a :class:`plan.freeplay.Setup`), measured
    from ``state`` (default: the run's initial state, ``core.reset`` with seed ``[run.seed, 0]``).

    Resets ``setup.reward`` to that state (the episode's start resets it again) and counts/times
    nothing into the run: the planner is copied, the reward's counters are reset afterwards."""
    core = setup.core
    if state is None:
        state = core.reset(np.random.default_rng([setup.cfg.run.seed, 0]), 1)[0]
    total, distinct = planned_states(setup.planner, core, state)
    setup.reward.reset(state)
    per_state = seconds_per_state(setup.reward, sample_states(setup.planner, core, state, MAX_BATCH))
    setup.reward.reset_counters()
    return Estimate(total, distinct, per_state, int(steps))


def _duration(seconds: float) -> str:
    if seconds < 10:
        return f"{seconds:.2g} s"  # a step of a fast run: "0.31 s", not "0 s"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def smaller_planner(planner_cfg: Any) -> dict[str, int]:
    """A planner a quarter of the trajectories and half the horizon (at least the elites and 1)."""
    return {"n_trajectories": max(planner_cfg.elites_size, planner_cfg.n_trajectories // 4),
            "horizon": max(1, planner_cfg.horizon // 2)}


def warning(est: Estimate, cfg: Any, runs: int = 1) -> str | None:
    """One line when ``est`` exceeds :data:`WARN_S`, else None: the estimate, what it is made of,
    and the ways out (``--reward.semantics.device cuda`` when the scorer runs on the CPU, a smaller
    planner with its own estimate, fewer steps)."""
    if est.seconds <= WARN_S:
        return None
    ways = []
    semantics = getattr(cfg.reward, "semantics", None)
    if semantics is not None and getattr(semantics, "enabled", True) and semantics.weight and \
            str(semantics.device).startswith("cpu"):
        ways.append("--reward.semantics.device cuda")
    small = smaller_planner(cfg.planner)
    share = (small["n_trajectories"] * small["horizon"]) / (cfg.planner.n_trajectories * cfg.planner.horizon)
    if share < 1:
        ways.append(f"a smaller planner (--planner.n_trajectories {small['n_trajectories']} --planner.horizon "
                    f"{small['horizon']}: about {_duration(est.seconds * share)})")
    ways.append("fewer --run.max_steps")
    where = f"{runs} runs, " if runs > 1 else ""
    return (f"flatplay plan: this will take about {_duration(est.seconds)} ({where}{est.steps} steps of about "
            f"{_duration(est.seconds_per_step)}: {est.distinct_per_step} of {est.states_per_step} imagined states "
            f"per step are distinct, {est.seconds_per_state:.3g} s each to render and score); to go faster: "
            + ", ".join(ways))
