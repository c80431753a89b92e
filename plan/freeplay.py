"""Free play: iCEM with the environment core as its ground-truth model (Section 2.4, ARCHITECTURE
"The data flow of one planning step"), and the episode loop that writes a run directory.

Per env step the planner samples action sequences ``[P, H, A]``; the core rolls them out from the
current state; the reward of every imagined state is (2.29), ``r = sum_k lambda_k(t) r_k``
(semantics (2.24), regularity RaIR (2.25), closeness (3.1)), computed by
:class:`flatplay.rewards.TotalReward` (identical states scored once, optional score cache). Costs
``-r`` go to the planner, which returns the first action of its best sequence; the env core applies
it, and the new real state is described by the same :class:`~flatplay.rewards.TotalReward`
(its terms, weights, total and every term's diagnostics), which is the step's record.

:func:`run` plays one episode into a run directory (:mod:`plan.rundir` persists, this module decides
what happens), resuming it exactly when asked.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from flatplay.envs import make_core
from flatplay.errors import check
from flatplay.judges import summary_verdict
from flatplay.rewards.total import TotalReward, Weighted
from plan.config import PlanConfig, build_terms, validate
from plan.icem import ICEM
from plan.rundir import RunDir


# --- building the pieces from a config --------------------------------------------------------------
@dataclass
class Setup:
    """Everything one free-play episode needs, built from a :class:`PlanConfig`.

    ``goals``: the terms whose ``reached(states)`` ends the episode (e.g. closeness with
    ``stop_when_reached``)."""

    cfg: PlanConfig
    core: Any
    reward: TotalReward
    planner: ICEM
    goals: list[Any] = field(default_factory=list)


def build(cfg: PlanConfig, models: dict[tuple, Any] | None = None) -> Setup:
    """Build the env core, the reward terms (from :data:`plan.config.TERMS`) and the planner,
    refusing misfits before any step.

    ``models``: scorers already loaded by an earlier build (keyed by their loader arguments); a
    build adds what it loads, so the seeds of one command load each model once.
    """
    validate(cfg)
    core = make_core(cfg.env.name, **cfg.env.params)
    built = build_terms(cfg, core, models)
    weighted = {name: Weighted(term, term_cfg.weight, term_cfg.schedule.at if term_cfg.schedule else None)
                for name, (term, term_cfg) in built.items()}
    reward = TotalReward(core, weighted, cache=cfg.run.cache)
    goals = [term for term, term_cfg in built.values() if term_cfg.ends_episode()]
    planner = ICEM(core.action_dim, rng=np.random.default_rng([cfg.run.seed, 1]), **vars(cfg.planner))
    return Setup(cfg, core, reward, planner, goals)


def _plain(value: Any) -> Any:
    """A diagnostic value of one state as JSON data (numpy scalars -> Python numbers)."""
    return value.item() if isinstance(value, np.generic) else value


# --- one episode ------------------------------------------------------------------------------------
class FreePlay:
    """The MPC loop of one episode: ``start(initial_state)`` then ``step()`` until ``done()``, or
    :meth:`run` into a run directory.

    ``history`` holds the states ``[t+1, D]``, actions ``[t, A]`` and valid flags ``[t]`` so far;
    ``records`` one dict per step (what steps.jsonl holds). ``state_dict()`` / ``load_state_dict()``
    capture everything needed to continue bit-identically (planner memory and RNG, history; the
    score cache is restored from the run directory).

    Hooks (e.g. experiment tracking), each a list of callables: ``on_start(run_dir)`` when
    :meth:`run` has prepared the run directory (fresh or resumed), ``on_step(record, state)`` after
    every step's record is saved (``state [D]``: the new real state, e.g. to render milestones),
    ``on_end(run_dir)`` after the outputs are written; ``on_iteration(done, n)`` within a step:
    ``done`` (a float in (0, n]) of its n planner iterations are scored, told after every iteration
    and after every chunk of images a slow model scored (e.g. to move a progress bar before the
    step ends).
    """

    def __init__(self, setup: Setup, on_start: Iterable[Callable[[Path], None]] = (),
                 on_step: Iterable[Callable[[dict[str, Any], np.ndarray], None]] = (),
                 on_end: Iterable[Callable[[Path], None]] = (),
                 on_iteration: Iterable[Callable[[int, int], None]] = ()):
        self.setup = setup
        self.core = setup.core
        self.planner = setup.planner
        self.reward = setup.reward
        self.names = self.reward.names
        self.on_start, self.on_step, self.on_end = list(on_start), list(on_step), list(on_end)
        self.on_iteration = list(on_iteration)
        self.records: list[dict[str, Any]] = []
        self.timings = {"rollout": 0.0, "render": 0.0, **{n: 0.0 for n in self.names}, "optimizer": 0.0}

    # episode start ---------------------------------------------------------------------------------
    def start(self, initial_state: np.ndarray) -> None:
        initial_state = np.asarray(initial_state, dtype=np.float64)
        self.reward.reset(initial_state)
        self.planner.reset()
        self.states = [initial_state]
        self.actions: list[np.ndarray] = []
        self.valid: list[bool] = []
        self.records = []
        self.initial_record = self.describe(initial_state, step=0)

    @property
    def t(self) -> int:
        return len(self.actions)

    @property
    def state(self) -> np.ndarray:
        return self.states[-1]

    # planning ----------------------------------------------------------------------------------------
    def cost_fn(self, t: int) -> Callable[[np.ndarray], np.ndarray]:
        """``actions [P, H, A] -> costs [P, H]`` = -(2.29) at env step ``t`` of the imagined states
        (2.32)-(2.34). Each call is one planner iteration (the ``on_iteration`` hooks hear of it)."""
        calls = [0]
        n = self.planner.n_inner_iterations

        def chunk_done(done: int, total: int) -> None:
            if done < total:  # the last chunk is the iteration's end, told below
                for hook in self.on_iteration:
                    hook(calls[0] + done / total, n)

        def cost(actions: np.ndarray) -> np.ndarray:
            t0 = time.perf_counter()
            states, _ = self.core.rollout(self.state, actions)
            self.timings["rollout"] += time.perf_counter() - t0
            p, h, d = states.shape
            self.reward.progress = chunk_done if self.on_iteration else None
            try:
                costs = -self.reward.total(states.reshape(p * h, d), t).reshape(p, h)
            finally:
                self.reward.progress = None
            calls[0] += 1
            for hook in self.on_iteration:
                hook(float(calls[0]), n)
            return costs
        return cost

    def step(self) -> dict[str, Any]:
        """Plan, act, and describe the new state; returns the step's record."""
        t_start = time.perf_counter()
        self.reward.reset_counters()
        before = dict(self.timings)
        action = self.planner.plan(self.cost_fn(self.t))
        next_state, valid = self.core.step(self.state[None], action[None])
        self.states.append(next_state[0])
        self.actions.append(action)
        self.valid.append(bool(valid[0]))
        for k, seconds in self.reward.timings.items():
            self.timings[k] += seconds
        spent = sum(self.timings[k] - before[k] for k in self.timings if k != "optimizer")
        self.timings["optimizer"] += (time.perf_counter() - t_start) - spent
        record = self.describe(next_state[0], step=self.t)
        record.update(valid=bool(valid[0]), action=action.tolist(),
                      evaluations=self.reward.n_evaluations, unique_evaluations=self.reward.n_unique,
                      seconds=time.perf_counter() - t_start)
        self.records.append(record)
        return record

    def describe(self, state: np.ndarray, step: int) -> dict[str, Any]:
        """The record of one real state: its reward terms (unweighted), the weights it was planned
        with (those of step ``step - 1``), the total (2.29) and every term's diagnostics."""
        out = self.reward.evaluate(np.asarray(state, dtype=np.float64)[None], max(step - 1, 0))
        rec: dict[str, Any] = {"step": step,
                               "terms": {n: float(out["parts"][n][0]) for n in self.names},
                               "weights": dict(out["weights"])}
        rec.update({key: _plain(values[0]) for key, values in out["diagnostics"].items()})
        rec["reward"] = float(out["total"][0])
        return rec

    def done(self) -> bool:
        """Stop at max_steps, at the reward threshold, or when a goal term is reached (closeness)."""
        run = self.setup.cfg.run
        if self.t >= run.max_steps:
            return True
        last = self.records[-1] if self.records else self.initial_record
        if run.reward_threshold is not None and last["reward"] >= run.reward_threshold:
            return True
        return any(bool(np.asarray(goal.reached(self.state[None]))[0]) for goal in self.setup.goals)

    # resume ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        out = {"step": np.array(self.t), "states": np.array(self.states),
               "actions": np.array(self.actions).reshape(self.t, self.core.action_dim),
               "valid": np.array(self.valid, dtype=bool)}
        out.update({f"icem_{k}": v for k, v in self.planner.state_dict().items()})
        return out  # the score cache is persisted separately, step by step (see run())

    def load_state_dict(self, data: dict[str, np.ndarray], records: list[dict[str, Any]]) -> None:
        """Continue from a saved state: the episode restarts from its initial state (term baselines
        are recomputed from it), then history, planner memory and cache (``cache_keys`` /
        ``cache_values``, when given) are restored."""
        states = np.asarray(data["states"], dtype=np.float64)
        check(states.ndim == 2 and states.shape[1] == self.core.state_dim,
              f"resume.npz holds states of shape {states.shape}, not [T+1, {self.core.state_dim}]")
        self.start(states[0])
        self.states = list(states)
        self.actions = list(np.asarray(data["actions"], dtype=np.float64))
        self.valid = [bool(v) for v in data["valid"]]
        self.planner.load_state_dict({k[5:]: data[k] for k in ("icem_mean", "icem_elites", "icem_rng")})
        if self.reward.cache_enabled and "cache_keys" in data:
            self.reward.load_cache(data["cache_keys"], data["cache_values"])
        self.records = list(records)

    # the run -----------------------------------------------------------------------------------------
    def summary(self, seconds: float) -> dict[str, Any]:
        """summary.json: steps, final reward terms, top class and probability, closeness, evaluations,
        and the independent judge's verdict on the final state (``judge``: :func:`summary_verdict`,
        null when ``run.judge`` is off or the env has no judge)."""
        records = [self.initial_record] + self.records
        last = records[-1]
        return {"steps": self.t, "reward": last["reward"], "terms": last["terms"], "weights": last["weights"],
                "top_class": last.get("top_class"), "top_prob": last.get("top_prob"),
                "entropy": last.get("entropy"), "rair": last.get("rair"),
                "closeness_reached": last.get("closeness_reached"),
                "first_reached_step": next((r["step"] for r in records if r.get("closeness_reached")), None),
                "evaluations": int(sum(r.get("evaluations", 0) for r in self.records)),
                "unique_evaluations": int(sum(r.get("unique_evaluations", 0) for r in self.records)),
                "seconds": float(seconds),
                "planning_seconds": float(sum(r.get("seconds", 0.0) for r in self.records)),
                "final_state": np.asarray(self.state).tolist(),
                "judge": summary_verdict(self.core, self.state, last.get("top_class"))
                if self.setup.cfg.run.judge else None}

    def run(self, out: str | Path, resume: bool = False, initial_state: np.ndarray | None = None, *,
            overwrite: bool = False) -> dict[str, Any]:
        """Play the episode into run directory ``out`` (continuing it with ``resume``), write its
        outputs and return the summary. A fresh run starts from ``initial_state`` or, by default,
        from ``core.reset`` with the seed ``[run.seed, 0]``; ``overwrite`` starts afresh over an
        earlier run (what ``flatplay demo`` does).

        The run directory is locked for the whole episode (a second process is refused) and, when
        resumed, validated before the first step (:func:`plan.rundir.validate`); a run that already
        finished is left untouched (its summary is returned, no hook is called)."""
        cfg = self.setup.cfg
        rundir = RunDir(out)
        with rundir.lock():
            saved = rundir.prepare(cfg, resume, overwrite=overwrite, core=self.core)
            if saved is not None and saved.summary is not None:
                return saved.summary
            return self._play(rundir, saved, initial_state)

    def _play(self, rundir: RunDir, saved: Any, initial_state: np.ndarray | None) -> dict[str, Any]:
        cfg = self.setup.cfg
        t0 = time.perf_counter()
        if saved is not None and saved.arrays is not None:
            self.load_state_dict({**saved.arrays, **(saved.cache or {})}, saved.records)
            t0 -= float(sum(r.get("seconds", 0.0) for r in saved.records))
        else:
            if initial_state is None:
                initial_state = self.core.reset(np.random.default_rng([cfg.run.seed, 0]), 1)[0]
            self.start(initial_state)
            rundir.write_steps([])
            self._save(rundir)
        for hook in self.on_start:
            hook(rundir.path)
        while not self.done():
            record = self.step()
            rundir.append_step(record)
            self._save(rundir)
            for hook in self.on_step:
                hook(record, self.state)
        summary = self.summary(time.perf_counter() - t0)
        rundir.write_outputs(self.core, np.array(self.states),
                             np.array(self.actions).reshape(self.t, self.core.action_dim),
                             np.array(self.valid, dtype=bool), [self.initial_record] + self.records, summary,
                             cfg.run.animation_frames, cfg.run.animation_fps)
        for hook in self.on_end:
            hook(rundir.path)
        return summary

    def _save(self, rundir: RunDir) -> None:
        """The resume state of step ``t``, with the score-cache entries not yet in the run directory."""
        chunk = self.reward.cache_arrays(start=rundir.n_cached) if self.reward.cache_enabled else None
        rundir.save(self.t, self.state_dict(), chunk)


Hook = Callable[..., None]


def run(setup: Setup, out: str | Path, resume: bool = False, initial_state: np.ndarray | None = None, *,
        on_start: Iterable[Hook] = (), on_step: Iterable[Hook] = (), on_end: Iterable[Hook] = (),
        overwrite: bool = False) -> dict[str, Any]:
    """Play one episode of ``setup`` into run directory ``out`` (see :meth:`FreePlay.run`; hooks as
    there)."""
    return FreePlay(setup, on_start=on_start, on_step=on_step, on_end=on_end).run(
        out, resume, initial_state, overwrite=overwrite)
