"""``flatplay demo [--env shapegrid|tangram] [--out DIR] [--seed N] [--steps N] [--section.key VALUE ...]``:
the README's first command.

Free play on ShapeGridWorld with ``builtin:digits`` from ``configs/plan/demo.yaml`` (or, with
``--env tangram``, on Tangram with ``builtin:tangram`` from ``configs/plan/demo_tangram.yaml``), sized
to finish in under 3 minutes on two CPU cores, writing a full run directory (it always starts afresh,
over an earlier run in ``--out``, under the run directory's lock), and printing the reward model's
top class with the independent judge's verdict. Any
further ``--section.key VALUE`` is a dotted override of the demo config, exactly as for
``flatplay plan`` (e.g. ``--reward.semantics.scorer model.safetensors``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from flatplay.atomic import check_output_folder
from flatplay.errors import ConfigError, FlatplayError, OneLineArgumentParser
from plan.cli import parse, play_all
from flatplay.runs import SUMMARY

REPO = Path(__file__).resolve().parents[1]
DEMO_CONFIGS = {"shapegrid": REPO / "configs" / "plan" / "demo.yaml",
                "tangram": REPO / "configs" / "plan" / "demo_tangram.yaml"}


def main(argv: list[str] | None = None) -> int:
    parser = OneLineArgumentParser(
        prog="flatplay demo", allow_abbrev=False,
        description="Free play with a shipped reward model (< 3 min on 2 CPUs): ShapeGridWorld with "
                    "builtin:digits, or Tangram with builtin:tangram.",
        epilog="Further --section.key VALUE arguments override the demo config (configs/plan/demo.yaml, "
               "configs/plan/demo_tangram.yaml) as in flatplay plan.")
    parser.add_argument("--env", choices=sorted(DEMO_CONFIGS), default="shapegrid",
                        help="shapegrid (builtin:digits, default) or tangram (builtin:tangram)")
    parser.add_argument("--out", default=None, help="run directory (default runs/demo, runs/demo_tangram)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="env steps (default: demo.yaml's run.max_steps)")
    parser.add_argument("--wandb", choices=("online", "offline", "disabled"), default=None,
                        help="log to wandb (shorthand for --run.wandb.mode; default disabled)")
    try:
        args, overrides = parser.parse_known_args(list(argv or []))
    except SystemExit as e:
        return int(e.code or 0)
    if overrides and not overrides[0].startswith("--"):
        raise ConfigError(f"flatplay demo takes options only, got {overrides[0]!r}")
    for token in overrides:
        if token.startswith("--") and "." not in token.split("=", 1)[0]:
            raise ConfigError(f"flatplay demo has no option {token.split('=', 1)[0]} (further options must be "
                              f"dotted config overrides such as --run.max_steps 10)")
    config = DEMO_CONFIGS[args.env]
    if not config.exists():
        raise FlatplayError(f"flatplay demo needs {config} (run it from a clone of the repository)")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.out is None:
        args.out = "runs/demo" if args.env == "shapegrid" else f"runs/demo_{args.env}"
    out = check_output_folder(args.out)
    extra = ["--config", str(config), "--run.seed", str(args.seed)]
    if args.steps is not None:
        if args.steps < 1:
            raise ConfigError(f"--steps must be >= 1, got {args.steps}")
        extra += ["--run.max_steps", str(args.steps)]
    if args.wandb is not None:
        extra += ["--wandb", args.wandb]
    cfg, _ = parse(extra + overrides)
    t0 = time.perf_counter()
    play_all(cfg, out, None, title="demo", overwrite=True)  # the demo always starts afresh
    summary = json.loads((out / SUMMARY).read_text())
    top = summary.get("top_class")
    print(f"flatplay demo: the reward model made {top!r} (p = {summary.get('top_prob', 0):.3f}) "
          f"in {time.perf_counter() - t0:.0f} s; {verdict_line(summary.get('judge'), top)}; "
          f"see {out / 'final.png'} and {out / 'animation.gif'}")
    return 0


def verdict_line(verdict: dict | None, top_class: str | None = None) -> str:
    """What the independent judge (flatplay.judges) saw in the final state, in words a newcomer reads
    right: its best guess and that guess's score against its threshold, then whether that confirms
    the reward model's ``top_class`` ("the judge recognizes nothing: its best guess is '3' at score
    0.43, below its threshold 0.58, so it does not confirm '9'")."""
    if not verdict:
        return "no judge for this env"
    guess, score, threshold = verdict.get("category"), verdict.get("score") or 0.0, verdict.get("threshold")
    if threshold is None:
        return f"the judge has no threshold here (not calibrated); its best guess is {guess!r} at score {score:.2f}"
    if not verdict.get("recognized"):
        seen = f"the judge recognizes nothing: its best guess is {guess!r} at score {score:.2f}, below its " \
               f"threshold {threshold:.2f}"
        return seen + (f", so it does not confirm {top_class!r}" if top_class is not None else "")
    seen = f"the judge recognizes {guess!r} (score {score:.2f}, at or above its threshold {threshold:.2f})"
    if top_class is None or verdict.get("agreed") is None:
        return seen
    return seen + (": it agrees with the reward model" if verdict.get("agreed") else
                   f": it disagrees with the reward model's {top_class!r}")
