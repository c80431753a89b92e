# The unregularized counterpart of builtin:digits for the recognizability study (issue 12, Section 3;
# docs/recognizability.md): configs/train/digits_builtin.yaml with the entropy penalty (3.2) off
# (kappa = lambda = 0) and no extra training data (random_size 0: no uniform-labelled random
# arrangements, scrambled_size 0: no scrambled digits with soft targets). Everything else is the same:
# the compact flatnet behind MNIST's frame (arch compact-framed), the first 10,000 MNIST training
# images (../shared/data/mnist) registered to the
# default ShapeGridWorld, held out the MNIST test set, 12 epochs, seed 0, one torch thread,
# deterministic. So the study compares exactly what regularization adds. Not shipped: scripts/recognizability_study.sh trains it into runs/recognizability/ and exports
#   flatplay train --config configs/train/digits_unregularized.yaml
#   flatplay export runs/recognizability/train/digits_unregularized/version_0/checkpoints/last.ckpt \
#     runs/recognizability/digits_unregularized.safetensors
seed_everything: 0
threads: 1
model:
  class_path: train.FlatnetModule
  init_args:
    arch: compact-framed
    kappa: 0.0
    lr: 0.001
data:
  class_path: train.DigitsGridDataModule
  init_args:
    source: mnist:../shared/data/mnist
    train_first: 10000      # the first 10,000 MNIST training images, as builtin:digits
    env_params: null        # the ShapeGridWorld defaults
    random_size: 0          # no uniform-labelled random arrangements
    scrambled_size: 0       # no scrambled digits
    scramble_power: 2.0     # unused without scrambled digits
    val_fraction: 0.2
    val_random: 1000        # held-out random arrangements: only measured (FP entropy), never trained on
    batch_size: 128
    seed: 0
trainer:
  max_epochs: 12
  deterministic: true
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/recognizability/train, name: digits_unregularized}
