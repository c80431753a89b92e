# The shipped default model builtin:digits (flatplay/scorers/builtin/digits.safetensors).
# Compact flatnet, entropy-regularized (3.2) with lambda = 0.4 and R = 3000 uniform-labelled random
# arrangements (Appendix E), trained on scikit-learn's bundled digits registered to the default
# ShapeGridWorld (28 x 28, 8 px circles, inverted, n_pixels 20).
# Why the middle of Table E.1 and not its corners (measured with `flatplay demo`, 3 seeds, 120 steps):
# - lambda 0.6, R 10000 (the previous builtin): flat everywhere (FP entropy 0.999, TP entropy ~0.66);
#   free play from a random start got no signal and ended at p ~ 0.10.
# - lambda 0, R 0: confident everywhere (FP entropy 0.55); the planner fools it within 60 steps
#   (p 0.99 on scattered dots that read as nothing).
# - lambda 0.4, R 3000: held-out accuracy 0.908, TP entropy 0.483, FP entropy 0.997: random starts are
#   nearly flat but not exactly, so iCEM finds a slope; but the demo (seeds 0-4) ended at p >= 0.94 on
#   loose scattered dots: only seed 4 (a "2") read as its top class, seed 2 ("4", p 0.94) looked like a 0.
# - + 3000 scrambled digits (this model; flatplay/data/scrambled.py): a training digit with a fraction
#   f ~ U(0, 1) of its cells moved to random free cells, soft target w * onehot + (1 - w) * uniform,
#   w = (1 - f)^2, trained like the random arrangements. A slope from random towards real digits that
#   ranks "more digit-like" higher. Held-out accuracy 0.900, TP entropy 0.462, FP entropy 0.996
#   (retrained after the float64 normalisation change in preprocessing; before: 0.903 / 0.462 / 0.996).
#   Demo seeds 0-4: "9" 0.993 (scattered), "2" 0.979, "2" 0.989, "2" 0.986, "9" 0.988 (a loop with a
#   tail): four of five read as their top class (strokes of a 2), against one of five before the
#   scrambled digits (the model trained before the preprocessing change gave "0" on seed 4). Power 1 (linear
#   weight) read 2-3 of 5 ("6" on seed 4 was scattered); 6000 scrambled with power 2 read 2-3 of 5.
#   Caveat: three of the five seeds make a "2" (less class variety than before).
# Made by scripts/make_builtin.sh (which rebuilds it and compares it byte for byte with the shipped file):
#   flatplay train --config configs/train/digits_builtin.yaml
# Deterministic: one seed for every generator (seed_everything, workers included; the DataModule's
# shuffling generator uses data.seed), deterministic algorithms (trainer.deterministic) and one torch
# thread (threads; CPU sums split by thread, so 1 vs 2 threads gave different weights).
seed_everything: 0
threads: 1
model:
  class_path: train.FlatnetModule
  init_args:
    arch: compact
    kappa: 0.4
    lr: 0.001
data:
  class_path: train.DigitsGridDataModule
  init_args:
    source: digits
    env_params: null        # the ShapeGridWorld defaults
    random_size: 3000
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
