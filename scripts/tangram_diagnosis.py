"""Why Tangram free play fails, in numbers (issue 20, part 2; docs/recognizability.md "Why").

    python scripts/tangram_diagnosis.py --closeness runs/diagnosis/house --oracle runs/diagnosis/oracle_seed_* \\
        --models builtin:tangram runs/old/tangram.safetensors

``--closeness RUN``: a finished closeness run to a library figure (configs/plan/tangram_closeness_house.yaml):
every 3rd state of its trajectory re-scored by each model (the figure's probability and the model's
top class, with the semantics reward's tau 0.01), beside the pose-based likeness of the figure
(:func:`flatplay.figures.figure_likeness`, sigma 0.08) and the judge's verdict. Does p(figure) rise
as the pieces arrive, or only at the last piece? ``--oracle RUN...``: free-play runs whose reward
was the judge's own score (scripts/tangram_oracle.py), one line each: how far the same planner gets
when the landscape is perfect.
"""

from __future__ import annotations

import sys

import numpy as np

from flatplay import runs
from flatplay.errors import FlatplayError, OneLineArgumentParser, check
from flatplay.figures import figure_likeness, figure_names
from flatplay.judges import judge_for
from flatplay.rewards.semantics import SemanticsReward
from flatplay.scorers import load_scorer


def closeness(run: str, models: list[str], every: int = 3) -> None:
    core = runs.run_core(run)
    check(core.name == "tangram", f"--closeness {run}: a {core.name} run, not a Tangram one")
    states = np.asarray(runs.read_trajectory(run, core)["states"])
    target = ((runs.read_config_data(run).get("reward") or {}).get("closeness") or {}).get("target")
    names = figure_names()
    check(target in names, f"--closeness {run}: not a closeness run to a library figure (target {target!r})")
    picked = sorted(set(range(0, len(states), every)) | {len(states) - 1})
    verdicts = judge_for(core).judge(states[picked])
    like = figure_likeness(states[picked], 0.08)[:, names.index(target)]
    probs = {m: SemanticsReward(load_scorer(m), tau=0.01, normalize=True).evaluate(None, core.render(states[picked]))["probs"]
             for m in models}
    print(f"closeness run {run} (target {target!r}): per step, p({target}) and top class per model, likeness, judge")
    print("| step | " + " | ".join(f"{m}: p({target}) (top)" for m in models) + f" | likeness of {target} | judge |")
    print("|---|" + "---|" * len(models) + "---|---|")
    for row, t in enumerate(picked):
        cells = [f"{p[row, names.index(target)]:.2f} ({names[int(p[row].argmax())]})" for p in probs.values()]
        print(f"| {t} | " + " | ".join(cells) + f" | {like[row]:.2f} | {verdicts.category[row]} {verdicts.score[row]:.2f}"
              + (" (recognized)" if verdicts.recognized[row] else "") + " |")


def oracle(run_dirs: list[str]) -> None:
    lines, recognized = [], []
    for run in run_dirs:  # every run read before anything is printed
        core = runs.run_core(run)
        check(core.name == "tangram", f"--oracle {run}: a {core.name} run, not a Tangram one")
        states = np.asarray(runs.read_trajectory(run, core)["states"])
        v = judge_for(core).judge(states[-1:])
        recognized.append(bool(v.recognized[0]))
        lines.append(f"  {run}: {v.category[0]} {v.score[0]:.3f}{' (recognized)' if v.recognized[0] else ''}, "
                     f"compactness {core.compactness(states[-1:])[0]:.2f}")
    print("judge-as-reward runs (the planner's ceiling):", *lines, f"  recognized in {sum(recognized)} of "
          f"{len(recognized)}", sep="\n")


def main(argv: list[str]) -> int:
    """Bad input (a missing or damaged run directory, an unknown scorer) is one line and exit 2."""
    try:
        return _main(argv)
    except FlatplayError as e:
        print(f"tangram_diagnosis.py: error: {e}", file=sys.stderr)
        return 2


def _main(argv: list[str]) -> int:
    parser = OneLineArgumentParser(prog="tangram_diagnosis.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--closeness", help="a finished closeness run directory")
    parser.add_argument("--models", nargs="*", default=["builtin:tangram"], help="scorer specs to re-score it with")
    parser.add_argument("--oracle", nargs="*", default=[], help="judge-as-reward run directories")
    args = parser.parse_args(argv)
    if args.closeness:
        closeness(args.closeness, args.models)
    if args.oracle:
        oracle(args.oracle)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
