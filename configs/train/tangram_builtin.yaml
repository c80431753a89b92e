# The shipped Tangram reward model builtin:tangram (flatplay/scorers/builtin/tangram.safetensors):
# stage 2 of Section 3.4.7 / Chapter 4. builtin:tangram-base (stage 1, configs/train/tangram_base.yaml:
# a plain contrastive CLIP-style model trained here from random weights) fine-tuned with the entropy
# penalty (3.2) and uniform-labelled random arrangements of the Tangram reset distribution
# (Appendix E's recipe, as builtin:digits), plus figures with pieces missing, displaced or split off
# given softened targets (the Tangram version of builtin:digits' scrambled digits: a slope from a
# random arrangement towards a figure) and heaps of pieces that are no figure.
# Made by scripts/make_tangram.sh (which rebuilds stage 1, trains this from the rebuild and compares
# both byte for byte with the shipped files):
#   flatplay train --config configs/train/tangram_builtin.yaml      # starts from builtin:tangram-base
#
# What changes from stage 1 (everything else is the same: architecture, prompts, the "A white canvas"
# baseline class, figure augmentations, seeds):
# - kappa 0.25 (3.2). Measured (6 epochs, 3000 random + 2000 partial figures): kappa 0.5 gave TP
#   entropy 0.54 at the same FP entropy 0.988 as 0.25 (TP entropy 0.26): 0.25 keeps figures confident.
# - random_size 4000 random arrangements (core.reset, the planner's own start distribution) with
#   uniform targets over all 12 training prompts (so uniform over the 11 figures as well).
# - partial_size 6000 partial figures, a third each: 1-7 pieces removed, or moved to random free
#   places (half of them near the figure: 7 moved near it is a heap that is no figure), or the figure
#   split into 2-3 random groups with all but the largest moved rigidly elsewhere; target
#   w * onehot + (1 - w) * uniform with w = (1 - a)^2, a = the area share of the moved/removed pieces.
# - heap_size 3000: random arrangements with 2-5 pieces heaped together, uniform targets.
#   Why the split groups and heaps: free play against models trained without them ended at p 0.91 and
#   0.83 on loose clusters of 3-4 pieces that are parts of a figure, not the figure (a CNN adds up
#   parts); the model trained with them gives those two end states 0.40 and 0.68 (0.71 and 0.83
#   without). Free play still finds such states (README: agreement with the silhouette judge).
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
