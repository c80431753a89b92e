"""``flatplay train``: LightningCLI over the flatplay modules and DataModules (configs/train/*.yaml).

    flatplay train --config configs/train/flatnet_04.yaml            # "fit" is implied
    flatplay train fit --config configs/train/clip_finetune.yaml --trainer.precision bf16-mixed
    flatplay train validate --config configs/train/flatnet_04.yaml --ckpt_path CKPT
    flatplay train fit --config X.yaml --ckpt_path runs/train/.../last.ckpt   # resume
    flatplay train fit --config X.yaml --print_config

Logging goes to CSV under ``runs/train/`` (relative to the current directory) by default;
``--trainer.logger WandbLogger --trainer.logger.offline true`` logs to Weights & Biases (offline
needs no network). Checkpoints are written atomically and carry the scorer metadata, so each
``.ckpt`` is a ``load_scorer`` spec. The run directory is printed when training starts and the
checkpoint path when it ends.

This module stays light (no torch, no Lightning at import) so that ``flatplay train --help``
answers at once; the Lightning parser lives in :mod:`train.lightning_cli` and is imported only when
a subcommand runs (``flatplay train fit --help`` lists every option and needs it).
"""

from __future__ import annotations

import sys

SUBCOMMANDS = ("fit", "validate", "test", "predict")

HELP = """\
usage: flatplay train [fit|validate|test|predict] --config FILE [--SECTION.KEY VALUE ...]

Train a reward model with Lightning (LightningCLI); "fit" is implied when no subcommand is given.

  flatplay train --config configs/train/flatnet_04.yaml                 train (fit)
  flatplay train validate --config X.yaml --ckpt_path CKPT              held-out accuracy / entropies
  flatplay train fit --config X.yaml --ckpt_path .../last.ckpt          resume a run
  flatplay train fit --config X.yaml --print_config                     the full resolved config

Common options (every key of a config file can be set this way):
  --config FILE              a config file (configs/train/*.yaml)
  --model.KEY / --data.KEY   model and DataModule arguments, e.g. --model.kappa 0.4
  --trainer.KEY              Lightning Trainer arguments, e.g. --trainer.max_epochs 5,
                             --trainer.accelerator gpu, --trainer.deterministic true
  --checkpoint.KEY           the ModelCheckpoint (last.ckpt is kept; with no monitor it is a link
                             to the latest checkpoint, so one file is written)
  --threads N                CPU threads for torch; with --trainer.deterministic true it defaults
                             to 1, so the result does not depend on the machine's thread count
  --seed_everything N        seed of every generator (configs set 0)

Output: CSV logs, config.yaml and checkpoints/ under runs/train/NAME/version_N (relative to the
current directory; --trainer.logger.init_args.save_dir DIR moves it). The run directory is printed
at the start, the checkpoint path at the end. Every .ckpt is a scorer spec; `flatplay export CKPT
OUT.safetensors` makes the portable file.

`flatplay train fit --help` lists every option (it loads Lightning, a few seconds)."""


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(HELP)
        return 0
    if argv[0] not in SUBCOMMANDS:
        argv = ["fit", *argv]
    from train.lightning_cli import run

    run(argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
