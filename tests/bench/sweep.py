"""Benchmark: throughput of a closeness sweep with 1 vs 2 local workers, and Ray's executor vs local.

The sweep is ``--runs`` seeds of the dense closeness house (configs/plan/tangram_closeness_house.yaml,
Section 3.3 settings) with ``stop_when_reached`` off, so every run plays exactly ``--steps`` steps
(60 steps is about a 5 s run on an idle core). Three timings of the same runs, each into a fresh
directory: local with 1 worker, local with 2 workers, Ray with 2 CPUs (started before the timing;
its start is reported apart); ``--repeats`` interleaves the three and keeps each one's best. Targets (issue 13): 2 workers >= 1.7x the throughput of 1; Ray's
overhead per run = (Ray wall - local wall) / runs x 2 workers <= 10% of what a run costs locally
(local 2-worker wall / runs x 2, outputs included).

    .venv/bin/python tests/bench/sweep.py                 # 8 runs of 60 steps
    .venv/bin/python tests/bench/sweep.py --tiny          # 4 runs of a tiny planner (quick check)
    .venv/bin/python tests/bench/sweep.py --no-ray --json out.json
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from plan.sweep import results as R  # noqa: E402
from plan.sweep.cli import run_sweep  # noqa: E402
from plan.sweep.config import SweepConfig, validate  # noqa: E402


def sweep_config(runs: int, steps: int, tiny: bool) -> SweepConfig:
    overrides = {"run.max_steps": steps, "run.animation_frames": 10, "reward.closeness.stop_when_reached": False}
    if tiny:
        overrides.update({"planner.n_trajectories": 16, "planner.elites_size": 4, "planner.n_inner_iterations": 1,
                          "planner.horizon": 4})
    cfg = SweepConfig(base=str(ROOT / "configs/plan/tangram_closeness_house.yaml"), overrides=overrides,
                      seeds=f"0-{runs - 1}", metrics=["reward", "steps"], title="sweep bench")
    validate(cfg)
    return cfg


def timed(cfg: SweepConfig, out: Path, **kw) -> dict:
    t0 = time.perf_counter()
    code = run_sweep(cfg, out, progress=False, plots=False, **kw)
    wall = time.perf_counter() - t0
    rows = R.read_sweep_csv(out / "sweep.csv")
    assert code == 0 and len(rows) == len(cfg.seed_list()), f"sweep into {out} failed"
    run_s = sum(float(r["seconds"]) for r in rows) / len(rows)
    return {"wall_s": wall, "runs": len(rows), "runs_per_s": len(rows) / wall, "mean_run_s": run_s,
            "rewards": [r["reward"] for r in rows]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per timing (default 8, tiny 4)")
    ap.add_argument("--steps", type=int, default=None, help="steps per run (default 60, tiny 10)")
    ap.add_argument("--tiny", action="store_true", help="a tiny planner: a quick check of the script")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray timing")
    ap.add_argument("--repeats", type=int, default=1, help="interleaved repeats, best wall time of each")
    ap.add_argument("--json", type=str, default=None, help="also write the numbers here")
    args = ap.parse_args(argv)
    runs = args.runs or (4 if args.tiny else 8)
    steps = args.steps or (10 if args.tiny else 60)
    cfg = sweep_config(runs, steps, args.tiny)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    res: dict = {"runs": runs, "steps": steps, "tiny": args.tiny, "repeats": args.repeats, "cpus": os.cpu_count(),
                 "load_before": os.getloadavg()}
    if not args.no_ray:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        res["ray_start_s"] = time.perf_counter() - t0
    try:
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            for k in range(args.repeats):  # interleaved, best of: load bursts of a shared machine hit all
                for name, kw in (("local_1", {"executor": "local", "workers": 1}),
                                 ("local_2", {"executor": "local", "workers": 2}),
                                 ("ray_2", {"executor": "ray"})):
                    if name == "ray_2" and args.no_ray:
                        continue
                    t = timed(cfg, Path(tmp) / f"{name}_{k}", **kw)
                    if name not in res or t["wall_s"] < res[name]["wall_s"]:
                        res[name] = t
    finally:
        if not args.no_ray:
            ray.shutdown()
    res["load_after"] = os.getloadavg()
    l1, l2 = res["local_1"], res["local_2"]
    res["speedup_2_vs_1"] = l2["runs_per_s"] / l1["runs_per_s"]
    print(f"sweep bench: {runs} runs x {steps} steps{' (tiny planner)' if args.tiny else ''}, "
          f"{os.cpu_count()} CPUs, load {res['load_before'][0]:.2f} before / {res['load_after'][0]:.2f} after")
    print(f"  local 1 worker : {l1['wall_s']:7.1f} s wall, {l1['runs_per_s']:.3f} runs/s, {l1['mean_run_s']:.2f} s/run")
    print(f"  local 2 workers: {l2['wall_s']:7.1f} s wall, {l2['runs_per_s']:.3f} runs/s, {l2['mean_run_s']:.2f} s/run")
    print(f"  2 vs 1 workers : {res['speedup_2_vs_1']:.2f}x throughput (target >= 1.7x)")
    if "ray_2" in res:
        r2 = res["ray_2"]
        overhead = (r2["wall_s"] - l2["wall_s"]) / runs * 2  # per run, 2 runs in parallel
        res["ray_overhead_per_run_s"] = overhead
        per_run = l2["wall_s"] / runs * 2  # what one run costs a worker locally, outputs included
        res["local_cost_per_run_s"] = per_run
        res["ray_overhead_fraction"] = overhead / per_run
        same = r2["rewards"] == l2["rewards"] == l1["rewards"]
        res["same_results"] = same
        print(f"  ray 2 CPUs     : {r2['wall_s']:7.1f} s wall, {r2['runs_per_s']:.3f} runs/s "
              f"(+ {res['ray_start_s']:.1f} s ray.init, once per sweep)")
        print(f"  ray vs local   : {r2['runs_per_s'] / l2['runs_per_s']:.2f}x throughput; overhead per run "
              f"{overhead:+.2f} s = {res['ray_overhead_fraction']:+.1%} of a {per_run:.2f} s run "
              f"(target <= 10%); identical rewards: {same}")
    if args.json:
        from flatplay import atomic

        atomic.write_json(args.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
