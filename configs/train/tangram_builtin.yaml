# The shipped Tangram reward model builtin:tangram (flatplay/scorers/builtin/tangram.safetensors):
# stage 2 of Section 3.4.7 / Chapter 4. builtin:tangram-base (stage 1, configs/train/tangram_base.yaml:
# a plain contrastive CLIP-style model trained here from random weights) fine-tuned with the entropy
# penalty (3.2) and uniform-labelled random arrangements of the Tangram reset distribution
# (Appendix E's recipe, as builtin:digits), plus figures with pieces missing or displaced given
# softened targets (the Tangram version of builtin:digits' scrambled digits: a slope from a random
# arrangement towards a figure).
# Made by scripts/make_tangram.sh (which rebuilds stage 1, trains this from the rebuild and compares
# both byte for byte with the shipped files):
#   flatplay train --config configs/train/tangram_builtin.yaml      # starts from builtin:tangram-base
#
# What changes from stage 1 (everything else is the same: architecture, prompts, "A white canvas"
# baseline class, figure augmentations, seeds):
# - kappa 0.25 (3.2). Measured (6 epochs, same data): kappa 0.5 gave TP entropy 0.54 at the same
#   FP entropy 0.988 as 0.25 (TP entropy 0.26): 0.25 keeps real figures confident.
# - random_size 3000 random arrangements (core.reset, the planner's own start distribution) with
#   uniform targets over all 12 training prompts (so uniform over the 11 figures as well).
# - partial_size 2000 partial figures: 1-4 pieces removed or moved to random free places, target
#   w * onehot + (1 - w) * uniform with w = (1 - a)^2, a = the area share of those pieces.
# - the text tower is frozen (freeze_text): the prompt and baseline embeddings (every template) stay
#   those of stage 1, only the vision tower is fine-tuned, at lr 3e-4.
seed_everything: 0
threads: 1
model:
  class_path: train.ClipFinetuneModule
  init_args:
    model: builtin:tangram-base   # make_tangram.sh passes its own stage-1 rebuild instead
    prefix: "a tangram of a "
    suffix: ""
    baseline_prompt: A white canvas
    kappa: 0.25
    random_weight: 1.0
    freeze_text: true
    lr: 0.0003
    weight_decay: 0.0
data:
  class_path: train.ClipRendersDataModule
  init_args:
    labelled: figures
    env: tangram
    env_params: null
    random_size: 4000
    val_random: 500
    val_fraction: 0.2
    image_size: 64
    figure_augmentations: 300
    max_shift: null
    max_rotation: 0.15
    mirror: true
    max_scale: 0.1
    piece_jitter: 0.006
    piece_jitter_rotation: 0.02
    partial_size: 6000
    partial_max_pieces: 7
    partial_near: 0.1
    partial_power: 2.0
    heap_size: 3000
    background_size: 300
    background_pieces: 2
    batch_size: 64
    seed: 0
trainer:
  max_epochs: 8
  deterministic: true
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/train, name: tangram_builtin}
