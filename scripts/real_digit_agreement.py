"""The agreement study's yardstick: the judge and a reward model on real handwriting.

    python scripts/real_digit_agreement.py builtin:digits runs/recognizability/digits_unregularized.safetensors

Free play is judged by whether the judge recognizes the reward model's top class in the final
creation (docs/recognizability.md). This script asks the same of MNIST test digits registered to the
default ShapeGridWorld grid (A.1.1) as the training digits are: the t10k images that the judge uses
neither as templates nor to validate (3,000; ``flatplay.judges.shapegrid.mnist_judge_data``), which no
shipped digits model trains on either. The rates are what a planner that built real handwriting, no
better and no worse, would score: **agreed** (the judge recognizes the model's top class), **fooled**
(top prob >= 0.9 and not agreed), both overall and among the digits the model is at least 0.5 / 0.9
sure of (free play ends at top prob 0.9-1.0). The model's probabilities are its softmax at
temperature 1, as the demo's reward reads them. Nothing here trains or changes anything.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from flatplay.errors import OneLineArgumentParser, check, script_main  # noqa: E402

BINS = (0.0, 0.5, 0.9)


def agreement_rates(probs: np.ndarray, categories: list[str], labels: np.ndarray, verdicts,
                    fooled_prob: float = 0.9, bins: tuple[float, ...] = BINS) -> dict:
    """Rates for states with reward-model probabilities ``probs [N, C]`` (over ``categories``), true
    ``labels [N]`` (category names) and the judge's ``verdicts`` of the same states: ``accuracy`` (the
    model's top class is the label), ``judge_right`` (the judge recognizes the label), and per lower
    bound ``b`` of the top prob (``bins``) the ``share`` of states at or above it, their ``agreed``
    rate (the judge recognizes the model's top class) and ``fooled`` rate (top prob >= ``fooled_prob``
    and not agreed), all over those states."""
    probs = np.asarray(probs, dtype=np.float64)
    check(probs.ndim == 2 and probs.shape == (len(labels), len(categories)),
          f"probs must be [N, {len(categories)}] for {len(labels)} labels, got {probs.shape}")
    top = np.asarray(categories, dtype=object)[probs.argmax(1)]
    top_prob = probs.max(1)
    labels = np.asarray(labels, dtype=object)
    agreed = np.asarray(verdicts.recognizes(list(top)), dtype=bool)
    fooled = (top_prob >= fooled_prob) & ~agreed
    out = {"n": int(len(labels)), "accuracy": float(np.mean(top == labels)),
           "judge_right": float(np.mean(verdicts.recognizes(list(labels)))), "by_top_prob": []}
    for low in bins:
        m = top_prob >= low
        n = int(m.sum())
        out["by_top_prob"].append({"min_top_prob": float(low), "n": n, "share": n / max(len(labels), 1),
                                   "agreed": float(agreed[m].mean()) if n else float("nan"),
                                   "fooled": float(fooled[m].mean()) if n else float("nan")})
    return out


def unused_test_digits(mnist: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(images, labels, t10k indices)`` of the MNIST test images the judge's bundled file does not hold."""
    from flatplay.data.mnist import load_mnist
    from flatplay.judges.shapegrid import mnist_judge_data

    images, labels = load_mnist(mnist, "test")
    check(len(images) == 10000, f"{mnist}: expected the 10,000 t10k images, found {len(images)}")
    data = mnist_judge_data()
    free = np.setdiff1d(np.arange(len(images)), np.union1d(data["template_index"], data["validation_index"]))
    return images[free], labels[free], free


def _main(argv: list[str] | None) -> int:
    parser = OneLineArgumentParser(prog="real_digit_agreement.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", default=["builtin:digits"], metavar="SCORER",
                        help="reward models (load_scorer specs; default builtin:digits)")
    parser.add_argument("--mnist", default=str(Path(__file__).resolve().parents[2] / "shared" / "data" / "mnist"),
                        help="the MNIST folder with t10k (default ../shared/data/mnist)")
    parser.add_argument("--n", type=int, default=0, help="use the first N of the unused test images (0: all)")
    parser.add_argument("--fooled-prob", type=float, default=0.9)
    args = parser.parse_args(argv)
    check(args.n >= 0, f"--n must be >= 0, got {args.n}")
    from flatplay.envs import make_core
    from flatplay.judges import judge_for
    from flatplay.judges.shapegrid import registered_states
    from flatplay.scorers import load_scorer
    from flatplay.scorers.base import states_logits

    check(0.0 <= args.fooled_prob <= 1.0, f"--fooled-prob must lie in [0, 1], got {args.fooled_prob}")
    core = make_core("shapegrid")
    judge = judge_for(core)
    scorers = [(spec, load_scorer(spec)) for spec in args.models]  # bad specs fail before any work
    for spec, scorer in scorers:
        check([str(c) for c in scorer.categories] == list(judge.categories),
              f"{spec}: its categories {list(scorer.categories)} are not the digits {list(judge.categories)}")
    images, labels, _ = unused_test_digits(args.mnist)
    if args.n:
        images, labels = images[:args.n], labels[:args.n]
    states = registered_states(core, images, np.random.default_rng(0))
    verdicts = judge.judge(states)
    names = np.array([str(int(v)) for v in labels])
    print(f"{len(states)} MNIST test digits the judge never saw, registered to the 28 x 28 grid (20 pixels)")
    print("| reward model | accuracy | judge recognizes the label | top prob >= | share | agreed | fooled |")
    print("|---|---|---|---|---|---|---|")
    for spec, scorer in scorers:
        z = np.asarray(states_logits(scorer, core, states), dtype=np.float64)
        p = np.exp(z - z.max(1, keepdims=True))
        p /= p.sum(1, keepdims=True)
        r = agreement_rates(p, list(scorer.categories), names, verdicts, args.fooled_prob)
        for row in r["by_top_prob"]:
            print(f"| {spec} | {r['accuracy']:.3f} | {r['judge_right']:.3f} | {row['min_top_prob']:g} | "
                  f"{row['share']:.3f} | {row['agreed']:.3f} | {row['fooled']:.3f} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Bad input (a missing MNIST folder, an unknown scorer) is one line and exit 2."""
    return script_main("real_digit_agreement.py", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
