"""The ``flatplay`` command: one entry point, one subcommand per job.

Each subcommand lives in the module that does its job and exposes ``main(argv) -> int``; this file
only dispatches, importing a subcommand's module when it is asked for so that ``flatplay --help``
stays fast. User mistakes (:class:`flatplay.errors.FlatplayError`) print one line and exit 2;
Ctrl-C exits 130 and SIGTERM 143, each with one line (a command may say more, e.g. how to resume).
"""

from __future__ import annotations

import importlib
import sys

# subcommand -> (module exposing main(argv) -> int, one-line description).
# Only commands that work are listed here.
COMMANDS: dict[str, tuple[str, str]] = {
    "score": ("flatplay.commands.score", "score images with a reward model: distribution, entropy, top class"),
    "register": ("flatplay.commands.register", "register an image on the ShapeGridWorld grid (A.1.1)"),
    "plan": ("plan.cli", "free play with iCEM and a semantic reward into a run directory"),
    "compare": ("plan.compare.cli", "compare reward models: noise, false/true-positive entropy, class preference"),
    "train": ("train.cli", "train a reward model with Lightning (configs/train/*.yaml; fit, validate)"),
    "export": ("train.export", "export a training checkpoint to the portable .safetensors format"),
    "gallery": ("flatplay.commands.gallery", "draw the Tangram figure library into one labelled image"),
    "demo": ("plan.demo", "free play on ShapeGridWorld with builtin:digits (< 3 min on 2 CPUs)"),
    "view": ("plan.viewer.cli", "a static site over runs, seeds, sweeps and comparisons (grid, step slider)"),
    "sweep": ("plan.sweep.cli", "a grid or random sweep of free-play runs, local worker processes or Ray"),
    "judge": ("flatplay.judges.cli", "judge runs with an observer independent of the reward model; agreement"),
    "agreement": ("plan.compare.recognizability", "the agreement study: free play per reward model, judged (docs/recognizability.md)"),
}


def _usage() -> str:
    lines = ["usage: flatplay COMMAND [options]   (flatplay COMMAND --help for its options)", "",
             "commands:"]
    width = max((len(n) for n in COMMANDS), default=0)
    lines += [f"  {n.ljust(width)}  {h}" for n, (_, h) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from flatplay.errors import FlatplayError, exit_status, sigterm_as_interrupt, signal_name

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    if argv[0] in ("-V", "--version"):
        from flatplay import __version__

        print(f"flatplay {__version__}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"flatplay: error: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    try:
        with sigterm_as_interrupt():  # SIGTERM unwinds like Ctrl-C (exit 143 instead of 130)
            module = importlib.import_module(COMMANDS[name][0])
            return int(module.main(rest) or 0)
    except FlatplayError as e:
        message = " ".join(line.strip() for line in str(e).splitlines() if line.strip())
        print(f"flatplay {name}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        detail = f"; {e.args[0]}" if e.args else ""  # e.g. how to resume (plan.cli)
        print(f"flatplay {name}: interrupted ({signal_name(e)}){detail}", file=sys.stderr)
        return exit_status(e)


if __name__ == "__main__":
    sys.exit(main())
