"""Benchmark: one free-play planning step end to end, with its time split.

Times one iCEM env step (Section 2.4) from a plan config: rollout in the env core, render, each
reward term (semantics, regularity, closeness) and the optimizer itself, plus evaluations per second and the share of
unique evaluations. The baseline, run in the same process on the same states, scores every imagined
state (no dedupe); the ratio is baseline seconds / deduped seconds.

    .venv/bin/python tests/bench/plan.py                       # ShapeGridWorld + a random compact flatnet
    .venv/bin/python tests/bench/plan.py --config configs/plan/tangram_closeness_house.yaml
    .venv/bin/python tests/bench/plan.py --scorer builtin:digits --steps 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from plan.config import from_dict  # noqa: E402
from plan.freeplay import FreePlay, build  # noqa: E402

DEFAULT = {
    "env": {"name": "shapegrid", "params": {}},
    "reward": {"semantics": {"weight": 1.0, "scorer": None}, "regularity": {"weight": 1.0, "params": {"precision": 1}}},
    "planner": {},
    "run": {"max_steps": 10, "seed": 0},
}


def random_flatnet(folder: Path, core) -> str:
    """A random compact flatnet export for the default env (scoring cost of the shipped model)."""
    from flatplay.scorers.checkpoint import make_meta, save_export
    from flatplay.scorers.flatnet import build_flatnet

    torch.manual_seed(0)
    meta = make_meta("flatnet", {"arch": "compact", "input_size": 28, "num_classes": 10},
                     [str(i) for i in range(10)], normalization={"mean": [0.5], "std": [0.5]},
                     render={"env": core.name, "params": core.params_dict()})
    return str(save_export(folder / "bench_flatnet.safetensors", build_flatnet("compact", 10, 28).state_dict(), meta))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="plan YAML (default: ShapeGridWorld, semantics + RaIR)")
    parser.add_argument("--scorer", help="override reward.semantics.scorer")
    parser.add_argument("--steps", type=int, default=3, help="env steps to time (after one warm-up step)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    data = yaml.safe_load(Path(args.config).read_text()) if args.config else json.loads(json.dumps(DEFAULT))
    data.setdefault("reward", {})
    data["run"] = {**data.get("run", {}), "cache": False}
    tmp = tempfile.TemporaryDirectory()
    sem = data["reward"].get("semantics")
    if sem and sem.get("weight"):
        if args.scorer:
            sem["scorer"] = args.scorer
        if not sem.get("scorer"):
            from flatplay.envs import make_core

            sem["scorer"] = random_flatnet(Path(tmp.name), make_core(data["env"]["name"], **data["env"].get("params", {})))
    cfg = from_dict(data)
    play = FreePlay(build(cfg))
    play.start(play.core.reset(np.random.default_rng(cfg.run.seed), 1)[0])
    play.step()  # warm-up (first model call, allocations)

    for k in play.timings:
        play.timings[k] = 0.0
    evals = unique = 0
    t0 = time.perf_counter()
    states_seen = []
    real_parts = play.reward.parts

    def parts(states):  # keep the imagined states for the baseline
        states_seen.append(states.copy())
        return real_parts(states)

    play.reward.parts = parts
    for _ in range(args.steps):
        rec = play.step()
        evals += rec["evaluations"]
        unique += rec["unique_evaluations"]
    total = time.perf_counter() - t0
    split = {k: v / args.steps for k, v in play.timings.items()}

    # baseline: score every imagined state of the same steps (no dedupe), same process
    t1 = time.perf_counter()
    for states in states_seen:
        play.reward.score(states)
    baseline_scoring = (time.perf_counter() - t1) / args.steps
    deduped_scoring = split["render"] + sum(split[name] for name in play.names)

    result = {
        "env": cfg.env.name, "scorer": cfg.reward.semantics.scorer if cfg.reward.semantics.enabled else None,
        "terms": play.names, "horizon": cfg.planner.horizon, "n_trajectories": cfg.planner.n_trajectories,
        "n_inner_iterations": cfg.planner.n_inner_iterations, "threads": args.threads, "steps_timed": args.steps,
        "seconds_per_step": total / args.steps, "split_seconds_per_step": split,
        "evaluations_per_step": evals / args.steps, "unique_share": unique / max(evals, 1),
        "evaluations_per_second": evals / total,
        "baseline_scoring_seconds_per_step": baseline_scoring,
        "deduped_scoring_seconds_per_step": deduped_scoring,
        "dedupe_speedup": baseline_scoring / max(deduped_scoring, 1e-12),
    }
    print(f"{'env':<22}{result['env']}  ({', '.join(play.names)}; P={cfg.planner.n_trajectories}, "
          f"H={cfg.planner.horizon}, iters={cfg.planner.n_inner_iterations}, threads={args.threads})")
    print(f"{'seconds / env step':<22}{result['seconds_per_step']:.3f}")
    for k, v in split.items():
        print(f"  {k:<20}{v:.4f} s  ({100 * v / result['seconds_per_step']:.0f} %)")
    print(f"{'evaluations / step':<22}{result['evaluations_per_step']:.0f}")
    print(f"{'unique share':<22}{100 * result['unique_share']:.1f} %")
    print(f"{'evaluations / s':<22}{result['evaluations_per_second']:.0f}")
    print(f"{'scoring, every state':<22}{baseline_scoring:.4f} s / step (baseline)")
    print(f"{'scoring, deduped':<22}{deduped_scoring:.4f} s / step   ratio {result['dedupe_speedup']:.2f}x")
    if args.json:
        from flatplay import atomic

        atomic.write_json(args.json, result)


if __name__ == "__main__":
    main()
