# builtin:tangram-base (flatplay/scorers/builtin/tangram-base.safetensors): stage 1 of the two stages
# of Section 3.4.7 / Chapter 4, the "pretrained CLIP" that stands in for real weights (none can be
# downloaded here). A plain contrastive CLIP-style model trained from random weights on renders of
# the Tangram figure library: cross-entropy of each render over the prompts (CLIP's image-to-text
# loss with every prompt of the set as a negative), no entropy penalty (kappa 0) and no random data.
# Stage 2 (configs/train/tangram_builtin.yaml -> builtin:tangram) fine-tunes it with (3.2) and
# uniform-labelled random arrangements.
# Made by scripts/make_tangram.sh (rebuilds both stages and compares them byte for byte):
#   flatplay train --config configs/train/tangram_base.yaml
#
# Model: an open_clip CLIP (image and text towers, embedding 64) built from model_cfg with random
# weights: a ModifiedResNet vision tower (layers 1-1-1-1, width 8) at 64 x 64 px (the env's 224 px
# renders are resized by the scorer's own bicubic preprocessing, and the DataModule resizes the
# training renders with that same function), a text transformer of 2 layers, width 32, 2 heads,
# context 32 (open_clip's BPE vocabulary, so any prompt tokenises). 1.95 M parameters, 7.8 MB.
# The logit scale is fixed at 100 (tau 0.01): what the semantics reward assumes of a CLIP scorer.
#
# Prompts: "a tangram of a {figure}" over the 11 library figures (flatplay/figures.py figure_names()),
# with five more templates trained in turn (prompt_templates) so that other prefixes/suffixes of the
# semantics reward are words the text tower has seen.
# The text baseline l_b of (2.22): baseline_prompt "A white canvas" (the semantics reward's default
# baseline) is one more prompt in the training softmax, paired with renders of an empty canvas or one
# with at most 2 pieces (background_size), so Psi_L(l_b) is a trained direction meaning "nothing
# built" and alpha_l subtracts it from every category prompt. It is not a category: scoring and the
# held-out numbers use the 11 figures only.
#
# Data: every figure plus 300 augmented copies (3311 renders; 20% held out): placed anywhere in the
# canvas (max_shift null), turned by up to +-0.15 pi, mirrored half of the time, zoomed by 0.9-1.1,
# each piece jittered by up to 0.006 canvas units and 0.02 pi. Deterministic: seed_everything and
# data.seed fix every generator, trainer.deterministic and threads 1 the arithmetic.
seed_everything: 0
threads: 1
model:
  class_path: train.ClipFinetuneModule
  init_args:
    model: tangram-clip-rn8-64        # names the architecture of model_cfg (random init, pretrained=None)
    model_cfg:
      embed_dim: 64
      init_logit_scale: 4.605170185988092   # ln 100 (kept fixed in training)
      vision_cfg: {image_size: 64, layers: [1, 1, 1, 1], width: 8}
      text_cfg: {context_length: 32, vocab_size: 49408, width: 32, heads: 2, layers: 2}
    prefix: "a tangram of a "
    suffix: ""
    baseline_prompt: A white canvas
    prompt_templates:
      - ["a ", ""]
      - ["", ""]
      - ["a picture of a ", ""]
      - ["a drawing of a ", ""]
      - ["a tangram of a ", " made of seven pieces"]
    kappa: 0.0                 # stage 1: no entropy penalty
    freeze_text: false         # both towers train from random weights
    lr: 0.001
    weight_decay: 0.0
data:
  class_path: train.ClipRendersDataModule
  init_args:
    labelled: figures
    env: tangram
    env_params: null           # the Tangram defaults (224 px colour renders) the planner uses
    random_size: 0             # stage 1: no random data
    val_random: 500            # held-out random arrangements (only measured)
    val_fraction: 0.2
    image_size: 64
    figure_augmentations: 300
    max_shift: null            # anywhere in the canvas
    max_rotation: 0.15
    mirror: true
    max_scale: 0.1
    piece_jitter: 0.006
    piece_jitter_rotation: 0.02
    partial_size: 0            # stage 1: no softened partial figures either
    background_size: 300       # the "A white canvas" renders
    background_pieces: 2
    batch_size: 64
    seed: 0
trainer:
  max_epochs: 8
  deterministic: true
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/train, name: tangram_base}
