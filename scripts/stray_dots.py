"""Where free play's stray dots come from, and what the reward model makes of them (issue 21, part 4).

    python scripts/stray_dots.py runs/demo/seed_* [--scorer SPEC]

For each finished ShapeGridWorld run and each stray cell of its final state (a lit cell no other
comes within ``STRAY_RADIUS`` = 3 cells of, Chebyshev: ``ShapeGridCore.stray_objects``, the cells
that ``stray_cells`` counts):

* its history: how many of its turns moved it, how many of them the env rejected (a move off the
  grid or onto a lit cell leaves it where it is), and whether it still sits at its random start;
* the landscape the planner saw for it: the stray put on every free cell in turn, the reward
  model's probability of the run's final class (mean and max by distance from the nearest other
  lit cell, Chebyshev) and on how many of those cells the judge would recognize that class.

The reward model is the run's own (its ``config.yaml``'s ``reward.semantics.scorer``) unless ``--scorer`` names another;
only the judge's verdicts are read, nothing is trained. Bad input is one line and exit 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay import judges, runs  # noqa: E402
from flatplay.errors import OneLineArgumentParser, check, script_main  # noqa: E402
from flatplay.rewards.entropy import softmax  # noqa: E402
from flatplay.scorers import load_scorer  # noqa: E402
from flatplay.scorers.base import states_logits  # noqa: E402

BANDS = ((1, 1), (2, 3), (4, 6), (7, 10), (11, 10_000))  # Chebyshev distance to the nearest other lit cell


def stray_landscape(core, scorer, judge, state: np.ndarray, i: int, category: str) -> dict:
    """Object ``i`` of ``state`` put on every free cell: the model's probability of ``category`` by
    distance band, the cells where the judge recognizes ``category``, and the probability where it is."""
    cells = core.cells(state)
    others = np.delete(cells, i, axis=0)
    w, h = int(core.params.width), int(core.params.height)
    grid = np.stack(np.meshgrid(np.arange(w), np.arange(h), indexing="xy"), -1).reshape(-1, 2)
    free = grid[~(grid[:, None, :] == others[None]).all(-1).any(1)]
    cand = np.repeat(np.asarray(state, dtype=np.float64)[None], len(free), 0)
    cand[:, 2 * i], cand[:, 2 * i + 1] = free[:, 0], free[:, 1]
    p = softmax(states_logits(scorer, core, cand).astype(np.float64))[:, scorer.categories.index(category)]
    dist = np.abs(free[:, None, :] - others[None]).max(-1).min(1)
    agreed = judge.judge(cand).recognizes([category] * len(cand))
    here = int(np.flatnonzero((free == cells[i]).all(1))[0])
    bands = {f"{lo}-{hi}" if hi < 10_000 else f">={lo}": (float(p[m].mean()), float(p[m].max()), int(m.sum()))
             for lo, hi in BANDS if (m := (dist >= lo) & (dist <= hi)).any()}
    return {"p_here": float(p[here]), "bands": bands, "judge_cells": int(agreed.sum()),
            "p_judge_cells": float(p[agreed].mean()) if agreed.any() else None, "free_cells": len(free)}


def stray_report(run_dir: str, scorer_spec: str | None = None) -> list[dict]:
    """One record per stray cell of the final state of ``run_dir`` (module docstring)."""
    core = runs.run_core(run_dir)
    check(core.name == "shapegrid" and core.params.persistency == 1 and core.params.selection != "agent",
          f"{run_dir}: a ShapeGridWorld run that moves one pixel at a time in turn is needed")
    semantics = (runs.read_config_data(run_dir).get("reward") or {}).get("semantics") or {}
    spec = scorer_spec or semantics.get("scorer")
    check(spec, f"{run_dir}: its config names no semantic scorer; give --scorer")
    scorer = load_scorer(spec)
    judge = judges.judge_for(core)
    traj = runs.read_trajectory(run_dir, core)
    states, valid = np.asarray(traj["states"], dtype=np.float64), np.asarray(traj["valid"], dtype=bool)
    final = states[-1]
    z = states_logits(scorer, core, final[None])[0]
    category = scorer.categories[int(np.argmax(z))]
    cells = core.cells(states)
    out = []
    for i in np.flatnonzero(core.stray_objects(final)):
        turns = np.flatnonzero(states[:-1, -2] == i)
        out.append({"run": str(run_dir), "object": int(i), "cell": cells[-1, i].tolist(), "class": category,
                    "turns": len(turns), "rejected": int((~valid[turns]).sum()),
                    "at_start": bool((cells[-1, i] == cells[0, i]).all()),
                    **stray_landscape(core, scorer, judge, final, i, category)})
    return out


def _main(argv: list[str] | None) -> int:
    parser = OneLineArgumentParser(prog="stray_dots.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished ShapeGridWorld run directories")
    parser.add_argument("--scorer", default=None, help="reward model to read the landscape with (default: the run's)")
    args = parser.parse_args(argv)
    reports = [(run, stray_report(run, args.scorer)) for run in args.runs]  # every run read before any line
    print("| run | object: cell | turns (rejected) | at its start | class: p there | p by distance: mean / max (cells)"
          " | cells where the judge agrees (mean p there) |")
    print("|---|---|---|---|---|---|---|")
    for run, records in reports:
        if not records:
            print(f"| {run} | no stray cell | | | | | |")
        for r in records:
            bands = "; ".join(f"{k}: {m:.3f} / {x:.3f} ({n})" for k, (m, x, n) in r["bands"].items())
            judged = f"{r['judge_cells']}" + (f" ({r['p_judge_cells']:.3f})" if r["judge_cells"] else "")
            print(f"| {run} | {r['object']}: ({r['cell'][0]}, {r['cell'][1]}) | {r['turns']} ({r['rejected']}) | "
                  f"{'yes' if r['at_start'] else 'no'} | {r['class']}: {r['p_here']:.3f} | {bands} | {judged} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Bad input (a missing or unfinished run, another env) is one line and exit 2."""
    return script_main("stray_dots.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
