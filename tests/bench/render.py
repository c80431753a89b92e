"""Rendering and dynamics benchmark (Appendix F.1, Table F.1).

For each environment, renders the same random states with our batched renderer and with a plain
per-image OpenCV loop (one drawing call per object per image, Table F.1's method) in one process,
and times batched ``step`` and ``rollout`` against a per-state loop over the same core. Prints a
table; ``--json PATH`` writes the numbers (images/s, states/s and the ratios ours / baseline).

    .venv/bin/python tests/bench/render.py --env shapegrid --n 2000 --json bench.json
    .venv/bin/python tests/bench/render.py --tiny     # seconds (also FLATPLAY_BENCH_TINY=1; the test suite)
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Callable

import numpy as np
from timing import best_time


def best_rate(fn: Callable[[], object], items: int, repeats: int) -> float:
    """Items per second of ``fn`` (best of ``repeats`` runs after one warm-up run)."""
    return items / best_time(fn, repeats)


def row(name: str, ours: float, baseline: float, unit: str) -> dict:
    return {"name": name, "ours": ours, "baseline": baseline, "ratio": ours / baseline, "unit": unit}


# --- ShapeGridWorld ------------------------------------------------------------------------------

def opencv_loop_shapegrid(core, states: np.ndarray) -> np.ndarray:
    """The per-image baseline: fill each image, then cv2.circle / cv2.rectangle per object."""
    import cv2

    p = core.params
    s, bg = p.size, (255 if p.invert else 0)
    fg = (255 - bg,) * 3
    cells = core.cells(states)
    out = np.empty((len(states),) + core.image_shape, dtype=np.uint8)
    for i in range(len(states)):
        image = out[i]
        image[:] = bg
        for x, y in cells[i]:
            if p.shape == "circle":
                cv2.circle(image, (int(x) * s + s // 2, int(y) * s + s // 2), s // 2, fg, -1)
            else:
                cv2.rectangle(image, (int(x) * s, int(y) * s), (int(x) * s + s - 1, int(y) * s + s - 1), fg, -1)
    return out


def bench_dynamics(env: str, core_cls, rng: np.random.Generator, args) -> list[dict]:
    """Batched ``step`` and ``rollout`` against a per-state loop, one object at a time (persistency 1)
    and all at once (persistency 0)."""
    rows = []
    for label, params in (("persistency 1", {}), ("persistency 0", {"persistency": 0})):
        c = core_cls(**params)
        s0 = c.reset(rng, args.n)
        a = rng.uniform(-1, 1, size=(args.n, c.action_dim))
        loop = lambda: [c.step(s0[i], a[i]) for i in range(args.n)]  # noqa: E731
        rows.append(row(f"{env} step, {label} (states/s)", best_rate(lambda: c.step(s0, a), args.n, args.repeats),
                        best_rate(loop, args.n, args.repeats), "states/s"))
        p, h = 100, 20
        seq = rng.uniform(-1, 1, size=(p, h, c.action_dim))

        def roll_loop():
            for i in range(p):
                cur = s0[0]
                for t in range(h):
                    cur, _ = c.step(cur, seq[i, t])

        rows.append(row(f"{env} rollout [{p},{h}], {label} (states/s)",
                        best_rate(lambda: c.rollout(s0[0], seq), p * h, args.repeats),
                        best_rate(roll_loop, p * h, args.repeats), "states/s"))
    return rows


def bench_shapegrid(args) -> list[dict]:
    from flatplay.envs.shapegrid import ShapeGridCore

    rows = []
    rng = np.random.default_rng(0)
    core = ShapeGridCore()  # Table A.1/A.2 defaults: 28 x 28 cells of 8 px, 20 circles
    states = core.reset(rng, args.n)
    ours = core.render(states)
    theirs = opencv_loop_shapegrid(core, states)
    agree = float((ours == theirs).mean())
    rows.append(row("shapegrid render (images/s)", best_rate(lambda: core.render(states), args.n, args.repeats),
                    best_rate(lambda: opencv_loop_shapegrid(core, states), args.n, args.repeats), "images/s"))
    rows[-1]["pixel_agreement"] = agree

    rows += bench_dynamics("shapegrid", ShapeGridCore, rng, args)
    return rows


# --- Tangram -------------------------------------------------------------------------------------

def opencv_loop_tangram(core, states: np.ndarray) -> np.ndarray:
    """The per-image baseline (Table F.1): a white image, then one cv2.fillConvexPoly per piece."""
    import cv2

    from flatplay.envs import geometry as geo

    size = core.params.image_size
    images = []
    for state in states:
        image = np.full((size, size, 3), 255, dtype=np.uint8)
        verts = geo.piece_vertices(state[:28].reshape(7, 4))
        for p in range(7):
            pts = np.rint(np.stack([verts[p, :, 0] * size, (1 - verts[p, :, 1]) * size], -1)).astype(np.int32)
            cv2.fillConvexPoly(image, pts, geo.COLORS[p])
        images.append(image)
    return np.stack(images)


def bench_tangram(args) -> list[dict]:
    from flatplay.envs.tangram import TangramCore

    rows = []
    rng = np.random.default_rng(0)
    core = TangramCore()  # Table A.4 best: continuous grid, x_step 5, r_step 4, persistency 1
    states = core.reset(rng, args.n)
    agree = float((core.render(states) == opencv_loop_tangram(core, states)).mean())
    rows.append(row("tangram render (images/s)", best_rate(lambda: core.render(states), args.n, args.repeats),
                    best_rate(lambda: opencv_loop_tangram(core, states), args.n, args.repeats), "images/s"))
    rows[-1]["pixel_agreement"] = agree

    rows += bench_dynamics("tangram", TangramCore, rng, args)
    return rows


BENCHES: dict[str, Callable] = {"shapegrid": bench_shapegrid, "tangram": bench_tangram}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=["shapegrid", "tangram", "all"], default="all")
    parser.add_argument("--n", type=int, default=2000, help="states per batch")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1, help="torch/OpenCV threads")
    parser.add_argument("--json", metavar="PATH", help="write the numbers here")
    parser.add_argument("--tiny", action="store_true", help="32 states, one repeat (also FLATPLAY_BENCH_TINY=1)")
    args = parser.parse_args(argv)
    if args.tiny or os.environ.get("FLATPLAY_BENCH_TINY") == "1":
        args.n, args.repeats = 32, 1

    import cv2

    cv2.setNumThreads(args.threads)
    names = list(BENCHES) if args.env == "all" else [args.env]
    results = {}
    for name in names:
        if name not in BENCHES:
            print(f"{name}: no benchmark yet", file=sys.stderr)
            continue
        results[name] = BENCHES[name](args)

    print(f"{'benchmark':<48} {'ours':>12} {'baseline':>12} {'ratio':>7}")
    for rows in results.values():
        for r in rows:
            print(f"{r['name']:<48} {r['ours']:>12.0f} {r['baseline']:>12.0f} {r['ratio']:>7.2f}")
    if args.json:
        from flatplay.atomic import write_json

        write_json(args.json, {"n": args.n, "repeats": args.repeats, "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
