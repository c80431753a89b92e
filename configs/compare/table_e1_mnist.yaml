# The Table E.1 study on real MNIST (issue 21; Appendix E, Section 3.4.7): the 14 distinct rows of
# Table E.1, each with the thesis's own arch (flatnetlite for Flatnet 0 and 1, flatnet for the rest),
# lambda (the kappa of the confidence penalty (3.2)) and R uniform-labelled random arrangements as
# the table gives them; R 22699 stands for the table's 60000 ("all training images": the 22,699 MNIST
# training images we have). Flatnet 12 has the settings of Flatnet 6 (flatnet, R 0, lambda 1.0) and
# is that run. Checkpoints: scripts/table_e1_study.sh (flatplay train --config
# configs/train/flatnet_mnist_NN.yaml, 2 epochs each on all 22,699 training images).
# Held out (true positives): the MNIST test set (t10k), never trained on; of it the part
# split_indices(10000, 0.2, seed 0) keeps as held out (2,000 images), from which n_true are drawn.
# Run: flatplay compare --config configs/compare/table_e1_mnist.yaml --out runs/compare/table_e1_mnist
env: {name: shapegrid, params: {}}   # the default grid the models were trained on (28 x 28, 8 px, inverted)
models:
  # scripts/table_e1_study.sh trains exactly the checkpoints listed here (comment a row out to skip it).
  - {spec: runs/table_e1_mnist/flatnet_mnist_00/study/checkpoints/last.ckpt, label: "Flatnet 0 (lite): lambda 0.0, R 0", reward: {tau: 1.0}}  # flatnetlite
  - {spec: runs/table_e1_mnist/flatnet_mnist_01/study/checkpoints/last.ckpt, label: "Flatnet 1 (lite): lambda 0.2, R 0", reward: {tau: 1.0}}  # flatnetlite
  - {spec: runs/table_e1_mnist/flatnet_mnist_02/study/checkpoints/last.ckpt, label: "Flatnet 2: lambda 0.2, R 0", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_03/study/checkpoints/last.ckpt, label: "Flatnet 3: lambda 0.4, R 0", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_04/study/checkpoints/last.ckpt, label: "Flatnet 4: lambda 0.6, R 0", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_05/study/checkpoints/last.ckpt, label: "Flatnet 5: lambda 0.8, R 0", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_06/study/checkpoints/last.ckpt, label: "Flatnet 6/12: lambda 1.0, R 0", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_07/study/checkpoints/last.ckpt, label: "Flatnet 7: lambda 0.0, R 10000", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_08/study/checkpoints/last.ckpt, label: "Flatnet 8: lambda 0.3, R 10000", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_09/study/checkpoints/last.ckpt, label: "Flatnet 9: lambda 0.7, R 10000", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_10/study/checkpoints/last.ckpt, label: "Flatnet 10: lambda 0.8, R 10000", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_11/study/checkpoints/last.ckpt, label: "Flatnet 11: lambda 1.0, R 10000", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_13/study/checkpoints/last.ckpt, label: "Flatnet 13: lambda 0.0, R 22699", reward: {tau: 1.0}}  # flatnet
  - {spec: runs/table_e1_mnist/flatnet_mnist_15/study/checkpoints/last.ckpt, label: "Flatnet 15: lambda 0.0, R 0", reward: {tau: 1.0}}  # flatnet
samples:
  n_random: 500        # random arrangements from the reset distribution (false positives)
  n_true: 300          # held-out registered MNIST test digits (true positives)
  n_rollouts: 10       # random rollouts from the first true creations (Fig. E.1/E.2)
  rollout_steps: 150
  source: mnist:../shared/data/mnist   # relative to the repository root (the study runs there)
  val_fraction: 0.2    # of the t10k files: the held-out part compare draws from
  split_seed: 0
resolution: {sizes: [7, 14, 21, 28]}   # Fig. 3.1
bootstrap: {n: 1000, level: 0.95}
seed: 0
title: "Table E.1 study on MNIST: entropy regularization and random data (flatnet / flatnetlite)"
