# The shipped default model builtin:digits (flatplay/scorers/builtin/digits.safetensors).
# Compact flatnet behind MNIST's own frame (arch compact-framed: flatplay.scorers.flatnet.MnistFrame,
# a parameter-free first layer that scales the ink's bounding box to 20 of 28 pixels and moves its
# centre of mass to the centre, as MNIST's images were made), entropy-regularized (3.2) with
# lambda = 0.4, R = 6000 uniform-labelled random arrangements (Appendix E) and 3000 scrambled digits
# with soft targets, trained on real MNIST (issue 21) registered to the default ShapeGridWorld
# (28 x 28, 8 px circles, inverted, n_pixels 20; registration A.1.1). Held out: the MNIST test set
# (t10k, 10,000 images), registered the same way.
# MNIST comes from ../shared/data/mnist (our copy: the full test set and the first 22,699 training
# images, torchvision's raw IDX names); anyone with torchvision's full download gets the same first
# images (data.source mnist:DIR reads DIR or DIR/MNIST/raw; add --data.init_args.download true to
# fetch it there). The relative path is taken from the repository root (scripts/make_builtin.sh sets
# FLATPLAY_DATA_ROOT, since it trains in another folder).
# Subsampled: the FIRST 10,000 training images (train_first), so that the rebuild takes a few minutes
# on one CPU core (measured below). How the recipe was found (docs/recognizability.md):
# - on scikit-learn's digits: lambda 0.6, R 10000 was flat everywhere (free play from a random start
#   got no signal); lambda 0, R 0 confident everywhere (the planner fools it within 60 steps);
#   lambda 0.4, R 3000 nearly flat on random starts but not exactly, so iCEM finds a slope;
# - + 3000 scrambled digits (flatplay/data/scrambled.py): a training digit with a fraction f ~ U(0, 1)
#   of its cells moved to random free cells, soft target w * onehot + (1 - w) * uniform, w = (1 - f)^2:
#   a slope from random towards real digits (demo seeds 0-4 read as their top class 4 of 5 times
#   against 1 of 5 without them, on scikit-learn's digits);
# - on MNIST ("Where the stray dots come from, MNIST's own frame, and graded strays"): the plain
#   compact network with R 3000 was fooled by creations that keep one dot at the grid's edge (it read
#   a digit wherever it sat); the frame plus R 6000 agreed in 13 of 20 demo seeds (fooled 5) against
#   10 (10), the frame alone 9 (11), R 6000 alone 6 (12), R 10000 with the frame 8 (9).
# Made by scripts/make_builtin.sh (which rebuilds it and compares it byte for byte with the shipped file):
#   flatplay train --config configs/train/digits_builtin.yaml
# Measured (`bash scripts/make_builtin.sh --install digits`, AMD EPYC, 21 December): 121 s wall on one
# core; held out accuracy 0.901, TP entropy 0.529, FP entropy 0.993, FP top prob 0.130. Free play at
# the demo settings, judged: 7 agreed / 2 fooled on seeds 0-9, 39 / 12 on seeds 0-59.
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
    init_args: {save_dir: runs/train, name: digits_builtin}
