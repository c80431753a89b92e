# Hard negatives from free play (README "Recognizable creations", docs/recognizability.md): the recipe
# of builtin:tangram (configs/train/tangram_builtin.yaml, stage 2 from builtin:tangram-base) with one
# more source of uniform-labelled training images: the states where builtin:tangram was >= 50 % sure
# of a figure in free play and the silhouette judge does not recognize it, mined from 40 demo runs
# whose seeds (100-139) are not the study's (0-9):
#   flatplay plan --config configs/plan/demo_tangram.yaml --seeds 100-139 --out runs/mine/tangram
#   flatplay judge runs/mine/tangram/seed_* --false-positives runs/mine/tangram_false_positives.npz
#   flatplay train --config configs/train/tangram_mined.yaml
# Everything else (data sizes, kappa, seeds, epochs) is builtin:tangram's, so the comparison of the two
# in free play measures the mined negatives alone.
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
    negatives: [runs/mine/tangram_false_positives.npz]
    batch_size: 64
    seed: 0
trainer:
  max_epochs: 8
  deterministic: true
  logger:
    class_path: lightning.pytorch.loggers.CSVLogger
    init_args: {save_dir: runs/train, name: tangram_mined}
