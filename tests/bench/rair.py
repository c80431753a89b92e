"""Benchmark: vectorised RaIR over a planner batch [P, H, n, d] against a per-state loop.

The baseline (same process) counts each state's relations with ``np.unique(..., axis=0)`` in a Python
loop, the obvious unvectorised implementation of (2.25)-(2.28). Prints a table; ``--json PATH`` writes
the numbers. Run: ``.venv/bin/python tests/bench/rair.py [--json out.json]`` (``--tiny`` or
``FLATPLAY_BENCH_TINY=1``: small batches, for the test suite).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from flatplay.atomic import write_json
from flatplay.rewards import rair
from flatplay.rewards.regularity import discretize, relations
from timing import best_time


def loop_rair(x: np.ndarray) -> np.ndarray:
    """Per-state baseline: unique rows and counts, one state at a time."""
    flat = x.reshape((-1,) + x.shape[-2:])
    out = np.empty(len(flat))
    for k, ents in enumerate(flat):
        d = relations(ents)
        _, counts = np.unique(discretize(d), axis=0, return_counts=True)
        p = counts / counts.sum()
        out[k] = np.sum(p * np.log(p))
    return out.reshape(x.shape[:-2])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the numbers to this JSON file")
    ap.add_argument("--tiny", action="store_true", help="small batches (also FLATPLAY_BENCH_TINY=1)")
    args = ap.parse_args(argv)
    tiny = args.tiny or os.environ.get("FLATPLAY_BENCH_TINY") == "1"
    rng = np.random.default_rng(0)
    rows = []
    for p, h, n in [(4, 3, 20), (3, 2, 23)] if tiny else [(100, 30, 20), (300, 10, 23), (50, 30, 50)]:
        x = rng.integers(0, 28, size=(p, h, n, 2)).astype(np.float64)
        np.testing.assert_allclose(rair(x), loop_rair(x), atol=1e-12)
        t_vec, t_loop = best_time(lambda: rair(x), warmup=False), best_time(lambda: loop_rair(x), 3, warmup=False)
        rows.append({"P": p, "H": h, "n": n, "vectorised_ms": 1e3 * t_vec, "loop_ms": 1e3 * t_loop,
                     "states_per_s": p * h / t_vec, "speedup": t_loop / t_vec})
    print(f"{'P':>4} {'H':>3} {'n':>3} {'vectorised ms':>14} {'loop ms':>9} {'states/s':>10} {'speedup':>8}")
    for r in rows:
        print(f"{r['P']:>4} {r['H']:>3} {r['n']:>3} {r['vectorised_ms']:>14.2f} {r['loop_ms']:>9.2f} "
              f"{r['states_per_s']:>10.0f} {r['speedup']:>8.1f}")
    if args.json:
        write_json(args.json, {"benchmark": "rair", "rows": rows})


if __name__ == "__main__":
    main()
