# The candidate for builtin:digits (issue 21, part 4; docs/recognizability.md, "Where the stray dots
# come from"): configs/train/digits_builtin.yaml with two changes, the network behind MNIST's frame
# (arch compact-framed, flatplay.scorers.flatnet.MnistFrame: the ink's bounding box scaled to 20 of 28
# pixels, its centre of mass centred) and R = 6000 uniform-labelled random arrangements instead of
# 3000. Everything else is builtin:digits' recipe: compact flatnet, entropy-regularized (3.2) with
# lambda = 0.4, 3000 scrambled digits with soft targets, the first 10,000 MNIST training images
# registered to the default ShapeGridWorld, held out the MNIST test set.
# Built with scripts/make_builtin.sh's pinned math (this config in place of digits_builtin.yaml; the
# same command ships it: `bash scripts/make_builtin.sh --install digits`), on the AMD EPYC of 21
# December: held out accuracy 0.901, TP entropy 0.529, FP entropy 0.993, FP top prob 0.130; free play
# at the demo settings (configs/plan/demo.yaml), judged: seeds 0-9 7 agreed / 2 fooled, 0-39 29 / 6
# (builtin:digits: 18 / 20; paired exact tests p = 0.019 and 0.001). The same recipe trained without
# the pins, a different network (mean |dp| 0.012 on MNIST images): 23 / 11 on seeds 0-39.
# Until it ships:
#   flatplay train --config configs/train/digits_framed.yaml
# Subsampled: the FIRST 10,000 training images (train_first), so that the rebuild takes a few minutes
# on one CPU core (measured below); the rest of the recipe is the one found on scikit-learn's digits:
# - lambda 0.6, R 10000: flat everywhere, free play from a random start got no signal;
# - lambda 0, R 0: confident everywhere, the planner fools it within 60 steps;
# - lambda 0.4, R 3000: nearly flat on random starts but not exactly, so iCEM finds a slope;
# - + 3000 scrambled digits (flatplay/data/scrambled.py): a training digit with a fraction f ~ U(0, 1)
#   of its cells moved to random free cells, soft target w * onehot + (1 - w) * uniform, w = (1 - f)^2:
#   a slope from random towards real digits (demo seeds 0-4 read as their top class 4 of 5 times
#   against 1 of 5 without them, on scikit-learn's digits).
# The frame alone agreed in 9 of 20 (seeds 0-19), R 6000 without the frame in 6 of 20, R 10000
# with it in 8 of 20.
# Deterministic: one seed for every generator (seed_everything, workers included; the DataModule's
# shuffling generator uses data.seed), deterministic algorithms (trainer.deterministic) and one torch
# thread (threads; CPU sums split by thread, so 1 vs 2 threads gave different weights).
seed_everything: 0
threads: 1
model:
  class_path: train.FlatnetModule
  init_args:
    arch: compact-framed
    kappa: 0.4
    lr: 0.001
data:
  class_path: train.DigitsGridDataModule
  init_args:
    source: mnist:../shared/data/mnist
    train_first: 10000      # the first 10,000 MNIST training images (of 22,699 here, 60,000 in all)
    env_params: null        # the ShapeGridWorld defaults
    random_size: 6000
    scrambled_size: 3000    # scrambled digits with soft targets (see above)
    scramble_power: 2.0     # one-hot weight (1 - f)^2
    val_fraction: 0.2
    val_random: 1000
    batch_size: 128
    seed: 0
trainer:
  max_epochs: 12
  deterministic: true       # torch.use_deterministic_algorithms(True)
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/train, name: digits_framed}
