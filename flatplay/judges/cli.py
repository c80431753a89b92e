"""``flatplay judge RUN_DIR...``: what an observer independent of the reward model recognizes in the
final state of each run, and whether it agrees with the reward model's top class (issue 12).

One line per run, then the agreement count; ``--json`` prints the results as JSON instead, ``--out
DIR`` also writes them to ``DIR/judge.json``, ``--every K`` judges every K-th state of each
trajectory too (with ``--json`` / ``--out``; the lines show the final state). ``--false-positives
FILE.npz`` writes the judged states (every ``--every`` K-th, default every state) where the reward
model was at least ``--min-prob`` sure of a class the judge does not recognize: hard negatives for
the model's next training (``ClipRendersDataModule(negatives=[FILE.npz])``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from flatplay import atomic
from flatplay.errors import ConfigError, OneLineArgumentParser, check_input

OUT_FILE = "judge.json"


def line(result: dict[str, Any]) -> str:
    """One human-readable line for one judged run."""
    f = result["final"]
    seen = f"recognized as {f['category']!r}" if f["recognized"] else f"not recognized (closest {f['category']!r})"
    threshold = result["threshold"]
    bar = "no threshold: calibration found none" if threshold is None else f"threshold {threshold:.3f}"
    text = f"{result['run']}: judge ({result['judge']}) {seen}, score {f['score']:.3f} ({bar})"
    if result["top_class"] is None:
        return text + "; the run records no reward-model top class"
    prob = result.get("top_prob")
    prob_text = f", p {prob:.3f}" if isinstance(prob, (int, float)) else ""
    verdict = "agreed" if result["agreed"] else "not agreed"
    return text + f"; reward model top class {result['top_class']!r}{prob_text}: {verdict}"


def main(argv: list[str] | None = None) -> int:
    """``flatplay judge``: judge run directories post hoc (see the module docstring)."""
    from flatplay.judges.run import false_positives, judge_run  # here: --help stays light (no plan import)

    parser = OneLineArgumentParser(prog="flatplay judge", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="finished run directories (flatplay plan --out)")
    parser.add_argument("--out", metavar="DIR", help=f"also write the results to DIR/{OUT_FILE}")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--every", type=int, metavar="K", help="also judge every K-th state of each trajectory")
    parser.add_argument("--false-positives", metavar="FILE.npz",
                        help="write the states where the reward model was sure of a class the judge does not "
                             "recognize (hard negatives for training; judged every --every K-th state, default 1)")
    parser.add_argument("--min-prob", type=float, default=0.5, metavar="P",
                        help="with --false-positives: the reward model's top probability that makes a state count "
                             "(default 0.5)")
    args = parser.parse_args(argv)
    if args.every is not None and args.every < 1:
        raise ConfigError(f"--every must be a positive integer, got {args.every}")
    if not 0.0 <= args.min_prob <= 1.0:
        raise ConfigError(f"--min-prob must lie in [0, 1], got {args.min_prob}")
    if args.false_positives is not None:
        atomic.check_output_file(args.false_positives, "--false-positives", (".npz",))
    if args.out is not None:  # a folder that can take judge.json, before anything is judged
        atomic.check_output_folder(args.out, "--out")
        atomic.check_output_file(Path(args.out) / OUT_FILE, "--out")
    for run in args.runs:  # refuse a bad argument before judging anything
        check_input(run, "run directory", "folder", ConfigError)
    every = args.every if args.every is not None or args.false_positives is None else 1
    results = [judge_run(run, every) for run in args.runs]
    if args.false_positives is not None:
        negatives = false_positives(results, args.min_prob)
        atomic.write_npz(args.false_positives, **negatives)
    for r in results:
        r.pop("states", None)
    with_class = [r for r in results if r["agreed"] is not None]
    agreed = sum(bool(r["agreed"]) for r in with_class)
    report = {"runs": results, "agreed": agreed, "with_top_class": len(with_class),
              "agreement": agreed / len(with_class) if with_class else None}
    if args.out:
        atomic.write_json(Path(args.out) / OUT_FILE, report)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for r in results:
            print(line(r))
        print(f"agreed: {agreed} of {len(with_class)} runs with a reward-model top class")
        if args.false_positives is not None:
            judged = sum(len(r["trajectory"]) for r in results)
            print(f"wrote {args.false_positives}: {len(negatives['states'])} false positives (top prob >= "
                  f"{args.min_prob:g}, not recognized) of {judged} judged states")
        if args.out:
            print(f"wrote {Path(args.out) / OUT_FILE}")
    return 0
