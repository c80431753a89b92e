#!/usr/bin/env bash
# Rebuild the two Tangram reward models (issue 12, part 2) and compare each with the shipped file:
#   builtin:tangram-base  stage 1, configs/train/tangram_base.yaml: a small open_clip CLIP trained from
#                         random weights on renders of the figure library (plain contrastive, kappa 0,
#                         no random data)
#   builtin:tangram       stage 2, configs/train/tangram_builtin.yaml: stage 1's rebuild fine-tuned
#                         with the entropy penalty (3.2), uniform-labelled random arrangements and
#                         partial figures with softened targets
#
#   bash scripts/make_tangram.sh              # rebuild both into runs/builtin/, compare
#   bash scripts/make_tangram.sh --install    # ... and replace the shipped files with the rebuilds
#   bash scripts/make_tangram.sh --check      # exit 1 unless both rebuilds are byte-identical (CI)
#   bash scripts/make_tangram.sh --out DIR
#
# For each stage: train (logs in OUT/NAME/), export to OUT/NAME.safetensors, print the held-out
# numbers (`flatplay train validate`: accuracy on held-out augmented figures, TP entropy, FP
# entropy and mean top probability on 500 held-out random arrangements; entropies normalised by
# log 11, at the models' tau 0.01), the wall and CPU time, then "identical" or how the rebuild
# differs from the shipped file (`build` in scripts/builtin_lib.sh). Both stages take about 4 minutes
# of CPU on one core together.
#
# Deterministic like scripts/make_builtin.sh: thread counts fixed (scripts/builtin_lib.sh), and
# trainer.deterministic + threads: 1 + seed_everything in the configs (one torch thread, seeded
# generators, deterministic algorithms), so a rebuild on the same machine kind is byte-identical to
# the shipped files.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/builtin_lib.sh  # PY, OUT, INSTALL, CHECK, status; parse_options, build
parse_options make_tangram 0 "$@"
INSTALL_HINT="bash scripts/make_tangram.sh --install replaces the shipped files"
time {
  build tangram-base configs/train/tangram_base.yaml
  build tangram configs/train/tangram_builtin.yaml --model.model tangram-base.safetensors  # stage 1's rebuild
  echo "== both stages (training, export, validation, comparison):"
}
if [ "$CHECK" -eq 1 ]; then exit "$status"; fi
