"""How many MNIST templates per digit the ShapeGridWorld judge needs (docs/recognizability.md, "How
many MNIST templates").

    python scripts/judge_template_counts.py 200,3 400,3 400,5 500,3 600,3 600,4 700,3

For each ``COUNT,K``: the judge's MNIST file is rebuilt from ../shared/data/mnist with COUNT
templates per digit (``make_mnist_templates(per_digit=COUNT)``, into a temporary folder; the
validation images are the same for every count), the judge with K nearest templates is calibrated
exactly as ``python -m flatplay.judges.calibrate`` does (1 % cap on random arrangements, no damage
checks) and one table row is printed. Nothing is stored: the shipped file and calibration stay as
they are.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay.errors import ConfigError, OneLineArgumentParser, check, script_main  # noqa: E402


def parse_setting(text: str) -> tuple[int, int]:
    """``"COUNT,K"`` -> ``(COUNT, K)``, both positive integers (one-line ConfigError otherwise)."""
    parts = text.split(",")
    try:
        count, k = (int(p) for p in parts)
    except ValueError:
        raise ConfigError(f"a setting is COUNT,K (two integers, e.g. 600,3), got {text!r}") from None
    check(count >= 1 and k >= 1, f"COUNT and K must be >= 1, got {text!r}")
    return count, k


def measure(mnist: str, count: int, k: int) -> dict:
    """The calibration entry of the judge with ``count`` MNIST templates per digit and ``k``, plus
    ``build_cpu_s`` (building its templates) and ``match_ms`` (CPU ms to score one random state,
    over 64)."""
    import numpy as np

    import flatplay.judges.shapegrid as sg
    from flatplay.envs import make_core
    from flatplay.judges.calibrate import calibrate

    shipped, cache = sg.MNIST_TEMPLATES, os.environ.get("XDG_CACHE_HOME")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["XDG_CACHE_HOME"] = tmp  # an empty template cache: build_cpu_s is the build (and its write)
        path = Path(tmp) / "templates.npz"
        sg.make_mnist_templates(mnist, path, per_digit=count)
        sg.MNIST_TEMPLATES = path
        sg.mnist_judge_data.cache_clear()
        sg.digit_templates.cache_clear()
        try:
            core = make_core("shapegrid")
            start = time.process_time()
            judge = sg.ChamferJudge(core, k=k)
            build = time.process_time() - start
            states = core.reset(np.random.default_rng(0), 64)
            start = time.process_time()
            judge.scores(states)
            match = (time.process_time() - start) / len(states) * 1000
            return {**calibrate(judge, checks=False), "build_cpu_s": build, "match_ms": match}
        finally:
            if cache is None:
                os.environ.pop("XDG_CACHE_HOME", None)
            else:
                os.environ["XDG_CACHE_HOME"] = cache
            sg.MNIST_TEMPLATES = shipped
            sg.mnist_judge_data.cache_clear()
            sg.digit_templates.cache_clear()


def _main(argv: list[str] | None) -> int:
    parser = OneLineArgumentParser(prog="judge_template_counts.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("settings", nargs="+", metavar="COUNT,K",
                        help="MNIST templates per digit and nearest templates averaged, e.g. 600,3")
    parser.add_argument("--mnist", default=str(Path(__file__).resolve().parents[2] / "shared" / "data" / "mnist"),
                        help="the MNIST folder with t10k (default ../shared/data/mnist)")
    args = parser.parse_args(argv)
    settings = [parse_setting(s) for s in args.settings]
    from flatplay.data.mnist import mnist_folder

    mnist_folder(args.mnist, "test")  # a missing folder is one line before any work
    print("| MNIST templates per digit, k | threshold | held-out MNIST: best right / recognized "
          "| scikit-learn digits | random | build CPU-s / match CPU-ms |")
    print("|---|---|---|---|---|---|")
    for count, k in settings:
        e = measure(args.mnist, count, k)
        b = e["true_by_set"]
        print(f"| {count}, {k} | {e['threshold']:.3f} | {b['mnist']['accuracy']:.3f} / {b['mnist']['recognized']:.3f} "
              f"| {b['digits']['recognized']:.3f} | {e['random']['recognized']:.3f} | "
              f"{e['build_cpu_s']:.1f} / {e['match_ms']:.1f} |", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Bad input (a setting that is not COUNT,K, a missing MNIST folder) is one line and exit 2."""
    return script_main("judge_template_counts.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
