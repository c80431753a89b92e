"""Hard negatives from free play, without the judge: the states finished runs reached, as one
``.npz`` for a DataModule's ``negatives`` (``data.negatives: [FILE.npz]``).

    python scripts/mine_states.py runs/hn21/mine0/seed_* --start 40 --every 5 --out runs/hn21/mined0.npz

From each run's trajectory it takes the states ``start, start + every, ...`` and the last one (the
first ``start`` steps are the random start and the first strokes, which the random arrangements
already cover). Nothing here looks at a judge's score or verdict, or at the reward model's: every
state the planner reached counts, so a model trained on them learns that what free play with
an earlier model makes is not, by itself, a category (the thesis's uniform-labelled negatives,
Appendix E, drawn from the planner's distribution instead of the reset distribution). All runs
must be of one env; the file records it (``env``) and the runs (``runs``, ``steps``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay import atomic, runs  # noqa: E402
from flatplay.errors import OneLineArgumentParser, check, script_main  # noqa: E402


def mine_states(run_dirs: list[str], start: int = 40, every: int = 5) -> dict[str, np.ndarray]:
    """``{"states" [N, D], "env", "runs" [N], "steps" [N]}`` from the finished runs ``run_dirs``."""
    check(start >= 0 and every >= 1, f"--start must be >= 0 and --every >= 1, got {start} and {every}")
    check(run_dirs, "no run directories given")
    states, names, steps, env = [], [], [], None
    for run in run_dirs:
        core = runs.run_core(run)
        check(env in (None, core.name), f"{run}: a {core.name} run among {env} runs")
        env = core.name
        traj = np.asarray(runs.read_trajectory(run, core)["states"], dtype=np.float64)
        last = len(traj) - 1
        picked = sorted(set(range(min(start, last), last + 1, every)) | {last})
        states.append(traj[picked])
        names += [str(run)] * len(picked)
        steps += picked
    return {"states": np.concatenate(states), "env": np.array(env), "runs": np.array(names),
            "steps": np.array(steps, dtype=np.int64)}


def _main(argv: list[str] | None) -> int:
    parser = OneLineArgumentParser(prog="mine_states.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished free-play run directories")
    parser.add_argument("--start", type=int, default=40, help="first step taken (default 40)")
    parser.add_argument("--every", type=int, default=5, help="take every K-th step (default 5)")
    parser.add_argument("--out", required=True, metavar="FILE.npz", help="where to write the states")
    args = parser.parse_args(argv)
    atomic.check_output_file(args.out, "--out", (".npz",))
    mined = mine_states(args.runs, args.start, args.every)
    atomic.write_npz(args.out, **mined)
    print(f"wrote {args.out}: {len(mined['states'])} {mined['env']} states from {len(args.runs)} runs")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Bad input (a missing or unfinished run, runs of two envs, a bad --out) is one line and exit 2."""
    return script_main("mine_states.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
