# Table E.1, Flatnet 0 (lite) on real MNIST (issue 21): arch flatnetlite, random training data R = 0,
# lambda (the kappa of the confidence penalty (3.2)) = 0.0.
# Appendix E: Adam, lr 1e-3, batch 128, MNIST registered to the default ShapeGridWorld (env_params:
# null = 28 x 28 grid, 8 px circles, inverted, n_pixels 20; registration A.1.1). Training images: all
# 22,699 MNIST training images we have (../shared/data/mnist holds the first 22,699 of the 60,000);
# validation: the MNIST test set (t10k, 10,000 images), registered the same way.
# Epochs: 2 (not stated in the thesis; sized so that the 14 distinct rows of Table E.1 with their own
# arch fit about an hour of one CPU core; docs/table_e1.md). Validation runs once, after the last epoch.
# Written by scripts/table_e1_study.sh to runs/table_e1_mnist/flatnet_mnist_00/study/.
# Run: flatplay train --config configs/train/flatnet_mnist_00.yaml
seed_everything: 0
threads: 1
model:
  class_path: train.FlatnetModule
  init_args:
    arch: flatnetlite
    kappa: 0.0
    lr: 0.001
data:
  class_path: train.DigitsGridDataModule
  init_args:
    source: mnist:../shared/data/mnist
    env_params: null
    random_size: 0
    val_random: 1000
    batch_size: 128
    seed: 0
trainer:
  max_epochs: 2
  check_val_every_n_epoch: 2
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/table_e1_mnist, name: flatnet_mnist_00, version: study}
