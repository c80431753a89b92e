#!/usr/bin/env bash
# Rebuild the shipped builtin models (flatplay/scorers/builtin/NAME.safetensors) from their committed
# configs (configs/train/NAME_builtin.yaml) and compare each with the shipped file.
#
#   bash scripts/make_builtin.sh                 # rebuild every builtin into runs/builtin/, compare
#   bash scripts/make_builtin.sh --install       # ... and replace the shipped files with the rebuilds
#   bash scripts/make_builtin.sh --check         # exit 1 unless every rebuild is byte-identical (CI)
#   bash scripts/make_builtin.sh --out DIR digits
#
# For each NAME: train (logs in OUT/NAME/), export to OUT/NAME.safetensors, print the held-out
# numbers (`flatplay train validate`: accuracy, TP entropy, FP entropy, FP top probability) and the
# time, then say "identical" or how the rebuild differs (max |probability difference| and top-class
# agreement on a fixed image set: 1000 random arrangements and every labelled image of the training
# source, rendered with the model's own grid; `build` in scripts/builtin_lib.sh). builtin:digits
# (MNIST from ../shared/data/mnist) takes about 2 CPU minutes; builtin:tangram-base and builtin:tangram are built
# together, in two stages, by scripts/make_tangram.sh.
#
# Deterministic: the thread counts are fixed (scripts/builtin_lib.sh; whatever the caller's
# OMP_NUM_THREADS) and in the training code (trainer.deterministic: true in the config pins torch to
# one thread, seeds every generator and turns on torch.use_deterministic_algorithms), so a rebuild
# on the same machine kind (CPU, these torch/numpy builds) is byte-identical to the shipped file.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/builtin_lib.sh  # PY, OUT, INSTALL, CHECK, NAMES, status; parse_options, build
parse_options make_builtin 1 "$@"
if [ ${#NAMES[@]} -eq 0 ]; then
  for f in flatplay/scorers/builtin/*.safetensors; do NAMES+=("$(basename "$f" .safetensors)"); done
fi
# The two Tangram models are built in two stages (stage 2 starts from stage 1): scripts/make_tangram.sh.
TANGRAM=0
SINGLE=()
for NAME in "${NAMES[@]}"; do
  case "$NAME" in tangram|tangram-base) TANGRAM=1 ;; *) SINGLE+=("$NAME") ;; esac
done
for NAME in "${SINGLE[@]}"; do
  [ -f "configs/train/${NAME}_builtin.yaml" ] || {
    echo "make_builtin: no config configs/train/${NAME}_builtin.yaml for builtin:$NAME" >&2; exit 2; }
done
if [ $TANGRAM -eq 1 ]; then
  FLAGS=(--out "$OUT")
  [ $INSTALL -eq 1 ] && FLAGS+=(--install)
  [ $CHECK -eq 1 ] && FLAGS+=(--check)
  PY=$PY bash scripts/make_tangram.sh "${FLAGS[@]}" || status=1
fi
for NAME in "${SINGLE[@]}"; do
  build "$NAME" "configs/train/${NAME}_builtin.yaml"
done
if [ "$CHECK" -eq 1 ]; then exit "$status"; fi
