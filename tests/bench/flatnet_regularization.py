"""Appendix E on this machine: does (3.2) flatten false positives, and do random arrangements help?

Trains the compact flatnet on the bundled digits registered to the default ShapeGridWorld, same
data and epochs for every row: lambda = 0 (baseline), lambda = 0.6, and lambda = 0.6 with R = 10000
uniform-labelled random arrangements (Table E.1's settings). Prints held-out accuracy and mean
normalised entropy on held-out digits (TP) and on 1000 held-out random arrangements (FP), and the
FP-entropy ratio to the baseline (the thesis saw about 1.5x).

    .venv/bin/python tests/bench/flatnet_regularization.py --epochs 12 [--json out.json]
    .venv/bin/python tests/bench/flatnet_regularization.py --tiny   # one epoch, small R (the test suite)
"""

from __future__ import annotations

import argparse
import os

import lightning as L
import torch

from flatplay.atomic import write_json
from train import DigitsGridDataModule, FlatnetModule

ROWS = [("lambda=0", 0.0, 0), ("lambda=0.6", 0.6, 0), ("lambda=0.6, R=10000", 0.6, 10000)]


def run(kappa: float, random_size: int, epochs: int, arch: str, seed: int, val_random: int = 1000) -> dict[str, float]:
    L.seed_everything(seed, verbose=False)
    dm = DigitsGridDataModule(source="digits", random_size=random_size, val_random=val_random, seed=seed)
    model = FlatnetModule(arch=arch, kappa=kappa)
    trainer = L.Trainer(max_epochs=epochs, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(model, dm)
    return {k.split("/")[1]: float(v) for k, v in trainer.callback_metrics.items() if k.startswith("val/")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=12)
    parser.add_argument("--arch", default="compact")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    parser.add_argument("--tiny", action="store_true",
                        help="first and last row, 1 epoch, R <= 100 (also FLATPLAY_BENCH_TINY=1)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    tiny = args.tiny or os.environ.get("FLATPLAY_BENCH_TINY") == "1"
    epochs = 1 if tiny else args.epochs
    rows = [ROWS[0], ROWS[-1]] if tiny else ROWS
    results = {name: run(kappa, min(r, 100) if tiny else r, epochs, args.arch, args.seed, 50 if tiny else 1000)
               for name, kappa, r in rows}
    base = results["lambda=0"]["fp_entropy"]
    print(f"{'model':<22} {'tp_acc':>7} {'tp_entropy':>10} {'fp_entropy':>10} {'fp_top_prob':>11} {'fp_ratio':>8}")
    for name, m in results.items():
        m["fp_entropy_ratio"] = m["fp_entropy"] / base
        print(f"{name:<22} {m['tp_acc']:>7.3f} {m['tp_entropy']:>10.3f} {m['fp_entropy']:>10.3f} "
              f"{m['fp_top_prob']:>11.3f} {m['fp_entropy_ratio']:>8.2f}")
    if args.json:
        write_json(args.json, {"epochs": epochs, "arch": args.arch, "seed": args.seed, "results": results})


if __name__ == "__main__":
    main()
