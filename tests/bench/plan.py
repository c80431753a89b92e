"""Benchmark: one free-play planning step end to end, with its time split by stage (issue 15).

Times iCEM env steps (Section 2.4) from a plan config: rollout in the env core, render, each reward
term (semantics, regularity, closeness), the model's forward alone, and the optimizer (everything
else: sampling, dedupe, the score cache), plus evaluations per second, the share of unique
evaluations and the process CPU time. Two paths are timed in the same process from the same start
state (so they play the same steps):

* ``new``: what ``flatplay plan`` does (state paths: a flatnet on the ShapeGridWorld grid reads
  states without renders; light terms and renders overlap the model, ``TotalReward(overlap=True)``);
* ``serial``: the new path without overlap (``overlap=False``): what overlap buys is serial / new;
* ``old``: every model scores renders, nothing overlaps (``state_paths=False, overlap=False``);
* ``ahead`` (only when asked for): the new path with the renders always drawn ahead by a worker
  thread (``overlap=True``; ``"auto"`` does so only for a model on an accelerator).

The criterion of issue 15 is ``non_scorer_share``: the share of a step that is not the semantics
term (the scorer, including its input preparation). A third number scores every imagined state of
the timed new-path steps again without dedupe (``dedupe_speedup``).

    .venv/bin/python tests/bench/plan.py --config configs/plan/demo.yaml --steps 10
    .venv/bin/python tests/bench/plan.py                       # ShapeGridWorld + a random compact flatnet
    .venv/bin/python tests/bench/plan.py --config configs/plan/tangram_clip.yaml \\
        --scorer openclip:ViT-B-32:random --device cuda --steps 3
    .venv/bin/python tests/bench/plan.py --config configs/plan/tangram_clip.yaml \\
        --scorer openclip:flatplay-bench-tiny:random           # Tangram renders + a 2-layer CLIP on a CPU
    .venv/bin/python tests/bench/plan.py --tiny                # seconds; what tests/test_benches.py runs

The paths are timed in interleaved rounds (``--repeats``, default 2) and the fastest round of each
is reported: the first path timed in a process would otherwise also pay its warm-up (oneDNN
primitives for each new batch shape, allocator growth), which made ``new`` look up to 1.4x slower
than ``serial`` on Tangram in one round.

``--tiny`` (or ``FLATPLAY_BENCH_TINY=1``): a 2-step run with a tiny planner, for the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from flatplay.rewards.total import TotalReward  # noqa: E402
from plan.config import from_dict  # noqa: E402
from plan.freeplay import FreePlay, build  # noqa: E402

DEFAULT = {
    "env": {"name": "shapegrid", "params": {}},
    "reward": {"semantics": {"weight": 1.0, "scorer": None}, "regularity": {"weight": 1.0, "params": {"precision": 1}}},
    "planner": {},
    "run": {"max_steps": 10, "seed": 0},
}
TINY_PLANNER = {"horizon": 2, "n_trajectories": 8, "n_inner_iterations": 1, "elites_size": 2}


def tiny_requested(flag: bool) -> bool:
    return bool(flag) or os.environ.get("FLATPLAY_BENCH_TINY") == "1"


def random_flatnet(folder: Path, core) -> str:
    """A random compact flatnet export for the env (the scoring cost of the shipped model)."""
    from flatplay.scorers.checkpoint import save_export, scorer_metadata
    from flatplay.scorers.flatnet import build_flatnet

    torch.manual_seed(0)
    meta = scorer_metadata("flatnet", {"arch": "compact", "input_size": 28, "num_classes": 10},
                           [str(i) for i in range(10)], normalization={"mean": [0.5], "std": [0.5]},
                           render={"env": core.name, "params": core.params_dict()})
    return str(save_export(folder / "bench_flatnet.safetensors", build_flatnet("compact", 10, 28).state_dict(), meta))


class StageCPU:
    """CPU seconds of each stage, whatever thread runs it (``time.thread_time`` around the core's
    ``rollout`` and ``render`` and every term's ``evaluate``): a split that the load of a shared
    machine does not blur, unlike wall seconds."""

    def __init__(self, play: FreePlay):
        self.seconds: dict[str, float] = {"rollout": 0.0, "render": 0.0, **{n: 0.0 for n in play.names}}
        core = play.core
        core.rollout = self._wrap("rollout", core.rollout)
        core.render = self._wrap("render", core.render)
        for name, term in play.reward.terms.items():
            if hasattr(term, "evaluate"):
                term.evaluate = self._wrap(name, term.evaluate)

    def _wrap(self, stage, fn):
        def timed(*a, **k):
            t0 = time.thread_time()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[stage] += time.thread_time() - t0
        return timed

    def reset(self) -> None:
        for k in self.seconds:
            self.seconds[k] = 0.0


class ModelClock:
    """Seconds spent in the models' forward passes: wraps each scorer's ``runner.forward`` (CUDA
    events on a GPU, so nothing is synchronised inside the loop; read after a step)."""

    def __init__(self, reward: TotalReward):
        self.seconds, self.events = 0.0, []
        for term in reward.terms.values():
            runner = getattr(getattr(term, "scorer", None), "runner", None)
            if runner is not None:
                runner.forward = self._wrap(runner.forward, runner.device)

    def _wrap(self, forward, device):
        def timed(x):
            if device.type == "cuda":
                start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
                start.record()
                y = forward(x)
                end.record()
                self.events.append((start, end))
                return y
            t0 = time.perf_counter()
            y = forward(x)
            self.seconds += time.perf_counter() - t0
            return y
        return timed

    def read(self) -> float:
        if self.events:
            torch.cuda.synchronize()
            self.seconds += sum(a.elapsed_time(b) for a, b in self.events) / 1e3
            self.events = []
        return self.seconds


def time_steps(play: FreePlay, steps: int, keep_states: bool = False) -> dict[str, Any]:
    """Warm-up step, then ``steps`` timed steps: wall and CPU seconds, stage split (exposed and
    hidden seconds), the model's forward, evaluations and unique share."""
    stages = StageCPU(play)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    play.step()  # warm-up (first model call, allocations)
    stages.reset()
    clock = ModelClock(play.reward)
    for k in play.timings:
        play.timings[k] = 0.0
    hidden = {k: 0.0 for k in play.reward.hidden}
    seen: list[np.ndarray] = []
    if keep_states:
        real_parts = play.reward.parts

        def parts(states):  # keep the imagined states for the every-state baseline
            seen.append(states.copy())
            return real_parts(states)
        play.reward.parts = parts
    evals = unique = 0
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        rec = play.step()
        for k, v in play.reward.hidden.items():
            hidden[k] += v
        evals += rec["evaluations"]
        unique += rec["unique_evaluations"]
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    episode = {"steps": steps + 1, "wall_seconds": time.perf_counter() - wall0,
               "cpu_seconds": time.process_time() - cpu0}
    if keep_states:
        play.reward.parts = real_parts
    split = {k: v / steps for k, v in play.timings.items()}
    semantics = split.get("semantics", 0.0)
    out = {"seconds_per_step": wall / steps, "cpu_seconds_per_step": cpu / steps,
           "split_seconds_per_step": split, "hidden_seconds_per_step": {k: v / steps for k, v in hidden.items()},
           "model_seconds_per_step": clock.read() / steps,
           "evaluations_per_step": evals / steps, "unique_share": unique / max(evals, 1),
           "evaluations_per_second": evals / wall,
           "non_scorer_share": (sum(split.values()) - semantics) / (wall / steps),
           "final_state": play.state.tolist(), "with_warm_up": episode}
    out["model_share"] = out["model_seconds_per_step"] / out["seconds_per_step"]
    cpu_split = {k: v / steps for k, v in stages.seconds.items()}
    cpu_split["optimizer"] = max(cpu / steps - sum(cpu_split.values()), 0.0)  # the rest of the process CPU
    out["cpu_split_seconds_per_step"] = cpu_split
    out["non_scorer_cpu_share"] = 1.0 - cpu_split.get("semantics", 0.0) / max(cpu / steps, 1e-12)
    out["states_seen"] = seen
    return out


def old_path(setup, state_paths: bool = False) -> Any:
    """The same setup without overlap, scoring renders only (the path before issue 15) or, with
    ``state_paths``, the states where a model reads them."""
    setup.reward = TotalReward(setup.core, setup.reward.weighted, cache=setup.cfg.run.cache,
                               overlap=False, state_paths=state_paths)
    return setup


def print_split(name: str, r: dict[str, Any]) -> None:
    step = r["seconds_per_step"]
    print(f"[{name}] seconds / env step   {step:.4f} wall, {r['cpu_seconds_per_step']:.4f} CPU "
          f"({r['evaluations_per_second']:.0f} evaluations/s, unique {100 * r['unique_share']:.1f} %)")
    for k, v in r["split_seconds_per_step"].items():
        extra = f"   + {r['hidden_seconds_per_step'][k]:.4f} s hidden behind the model" \
            if r["hidden_seconds_per_step"].get(k, 0.0) > 0 else ""
        print(f"    {k:<18}{v:.4f} s  ({100 * v / step:4.1f} %){extra}")
    print(f"    {'(model forward)':<18}{r['model_seconds_per_step']:.4f} s  ({100 * r['model_share']:4.1f} %, "
          "with the step record's own scoring)")
    print(f"    non-scorer share  {100 * r['non_scorer_share']:.1f} % of the wall time "
          "(the stages above but semantics)")
    cpu = r["cpu_seconds_per_step"]
    shares = ", ".join(f"{k} {100 * v / cpu:.1f} %" for k, v in r["cpu_split_seconds_per_step"].items())
    print("    CPU split         " + shares
          + f"  -> non-scorer {100 * r['non_scorer_cpu_share']:.1f} % of the CPU time")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="plan YAML (default: ShapeGridWorld, semantics + RaIR)")
    parser.add_argument("--scorer", help="override reward.semantics.scorer")
    parser.add_argument("--device", help="override reward.semantics.device (cpu, cuda, cuda:N)")
    parser.add_argument("--steps", type=int, default=3, help="env steps to time per path (after a warm-up step)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--planner", action="append", default=[], metavar="KEY=VALUE",
                        help="override a planner setting, e.g. --planner n_trajectories=32 (repeatable)")
    parser.add_argument("--paths", default="new,serial,old", help="which paths to time (new, serial, old, ahead)")
    parser.add_argument("--repeats", type=int, default=2,
                        help="interleaved repeats of every path; the fastest of each is reported (default 2: "
                             "the first round also warms the process up for every path)")
    parser.add_argument("--episode", action="store_true",
                        help="time the config's whole episode (run.max_steps steps, warm-up included)")
    parser.add_argument("--tiny", action="store_true", help="a seconds-long run (also FLATPLAY_BENCH_TINY=1)")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    tiny = tiny_requested(args.tiny)

    data = yaml.safe_load(Path(args.config).read_text()) if args.config else json.loads(json.dumps(DEFAULT))
    data.setdefault("reward", {})
    data["run"] = {**data.get("run", {}), "cache": bool(data.get("run", {}).get("cache", False))}
    steps = 1 if tiny else (int(data["run"].get("max_steps", 100)) - 1 if args.episode else args.steps)
    for item in args.planner:
        key, _, value = item.partition("=")
        data["planner"] = {**data.get("planner", {}), key: yaml.safe_load(value)}
    if tiny:
        data["planner"] = {**data.get("planner", {}), **TINY_PLANNER}
    tmp = tempfile.TemporaryDirectory()
    if args.scorer and "flatplay-bench-tiny" in args.scorer:  # the 2-layer CLIP of tests/bench/gpu.py
        from gpu import register_tiny_model

        register_tiny_model(Path(tmp.name))
    sem = data["reward"].get("semantics")
    if sem and sem.get("weight"):
        if args.scorer:
            sem["scorer"] = args.scorer
        if args.device:
            sem["device"] = args.device
        if not sem.get("scorer") or tiny and not args.scorer:
            from flatplay.envs import make_core

            core = make_core(data["env"]["name"], **data["env"].get("params", {}))
            sem["scorer"] = random_flatnet(Path(tmp.name), core)
    cfg = from_dict(data)
    models: dict = {}
    start = None
    results = {}
    names = [p for p in args.paths.split(",") if p]
    if not names or names[0] != "new" or not set(names) <= {"new", "serial", "old", "ahead"}:
        parser.error("--paths: a comma-separated list starting with new, from new, serial, old, ahead")
    if args.repeats < 1:
        parser.error("--repeats: at least 1")
    repeats = 1 if tiny else args.repeats
    finals = []
    for _ in range(repeats):  # interleaved, so that no path alone pays the process's warm-up
        for name in names:
            setup = build(cfg, models)
            if name == "ahead":
                setup.reward = TotalReward(setup.core, setup.reward.weighted, cache=setup.cfg.run.cache, overlap=True)
            elif name != "new":
                setup = old_path(setup, state_paths=name == "serial")
            play = FreePlay(setup)
            if start is None:
                start = play.core.reset(np.random.default_rng(cfg.run.seed), 1)[0]
            play.start(start)
            r = time_steps(play, steps, keep_states=name == "new")
            play.reward.close()
            finals.append(r["final_state"])
            if name not in results or r["seconds_per_step"] < results[name]["seconds_per_step"]:
                results[name] = r  # the fastest repeat of each path

    new = results["new"]
    t1 = time.perf_counter()
    baseline_play = FreePlay(old_path(build(cfg, models)))
    baseline_play.start(start)
    for states in new.pop("states_seen"):
        baseline_play.reward.score(states)
    every_state = (time.perf_counter() - t1) / steps
    deduped = new["split_seconds_per_step"]["render"] + sum(new["split_seconds_per_step"][n] for n in
                                                           baseline_play.names)
    same = all(f == new["final_state"] for f in finals)
    result = {
        "env": cfg.env.name, "scorer": cfg.reward.semantics.scorer if cfg.reward.semantics.enabled else None,
        "device": cfg.reward.semantics.device, "terms": baseline_play.names, "horizon": cfg.planner.horizon,
        "n_trajectories": cfg.planner.n_trajectories, "n_inner_iterations": cfg.planner.n_inner_iterations,
        "cache": cfg.run.cache, "threads": args.threads, "steps_timed": steps, "repeats": repeats, "tiny": tiny,
        "load_average": os.getloadavg()[0], "cpu_count": os.cpu_count(),
        "paths": {k: {kk: vv for kk, vv in v.items() if kk not in ("states_seen", "final_state")}
                  for k, v in results.items()},
        "same_steps": same, "every_state_scoring_seconds_per_step": every_state,
        "deduped_scoring_seconds_per_step": deduped, "dedupe_speedup": every_state / max(deduped, 1e-12),
    }
    for name in ("old", "serial", "ahead"):
        if name in results:
            result[f"speedup_vs_{name}_wall"] = results[name]["seconds_per_step"] / new["seconds_per_step"]
            result[f"speedup_vs_{name}_cpu"] = results[name]["cpu_seconds_per_step"] / new["cpu_seconds_per_step"]
    print(f"{result['env']}  ({', '.join(result['terms'])}; P={cfg.planner.n_trajectories}, H={cfg.planner.horizon}, "
          f"iters={cfg.planner.n_inner_iterations}, cache={cfg.run.cache}, threads={args.threads}, "
          f"best of {repeats} interleaved repeats, "
          f"load {result['load_average']:.1f} on {result['cpu_count']} CPUs)")
    for name, r in results.items():
        print_split(name, r)
    for name in ("old", "serial", "ahead"):
        if name in results:
            print(f"new vs {name} path: {result[f'speedup_vs_{name}_wall']:.2f}x wall, "
                  f"{result[f'speedup_vs_{name}_cpu']:.2f}x CPU per step")
    for name, r in results.items():
        e = r["with_warm_up"]
        print(f"[{name}] {e['steps']} steps with the warm-up: {e['wall_seconds']:.1f} s wall, "
              f"{e['cpu_seconds']:.1f} s CPU")
    print(f"same steps on every path: {same}")
    print(f"scoring every imagined state {every_state:.4f} s / step vs deduped {deduped:.4f} s "
          f"({result['dedupe_speedup']:.2f}x)")
    if args.json:
        from flatplay import atomic

        atomic.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
