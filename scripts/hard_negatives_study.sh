#!/usr/bin/env bash
# Hard negatives mined from free play (docs/hard_negatives.md): train builtin:tangram's recipe again
# with one more source of uniform-labelled images, the states where builtin:tangram itself was >= 50 %
# sure of a figure in free play that the silhouette judge does not recognize, and compare the two in
# free play (10 seeds each, judged). Each step is skipped when its output exists (FORCE=1 redoes all):
#   1. 40 runs of the Tangram demo with builtin:tangram, seeds 100-139 (not the comparison's 0-9):
#      runs/mine/tangram/seed_K (about 12 minutes on one core)
#   2. flatplay judge runs/mine/tangram/seed_* --false-positives runs/mine/tangram_false_positives.npz
#   3. flatplay train --config configs/train/tangram_mined.yaml (from builtin:tangram-base, as stage 2
#      of builtin:tangram), exported to runs/mine/tangram_mined.safetensors (about 4 minutes)
#   4. flatplay agreement --config configs/compare/tangram_mined.yaml --doc docs/hard_negatives.md
# One torch thread per run (reproducible bit for bit on the same machine kind). Extra arguments go to
# flatplay agreement.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
MINE=runs/mine
NEG=$MINE/tangram_false_positives.npz
MODEL=$MINE/tangram_mined.safetensors
if [[ -n ${FORCE:-} ]]; then rm -rf "$MINE/tangram" "$NEG" "$MODEL" "$MINE/train"; fi
echo "== free play with builtin:tangram, seeds 100-139"
"$PY" -m flatplay.cli plan --config configs/plan/demo_tangram.yaml --seeds 100-139 --out "$MINE/tangram" --resume
if [[ ! -f $NEG ]]; then
  echo "== its false positives (flatplay judge --false-positives)"
  "$PY" -m flatplay.cli judge "$MINE"/tangram/seed_* --false-positives "$NEG" | tail -n 2
fi
if [[ ! -f $MODEL ]]; then
  echo "== train configs/train/tangram_mined.yaml"
  rm -rf "$MINE/train"
  "$PY" -m flatplay.cli train --config configs/train/tangram_mined.yaml \
    --trainer.logger.init_args.save_dir "$MINE/train" --trainer.logger.init_args.version study \
    --trainer.enable_progress_bar false --trainer.enable_model_summary false
  "$PY" -m flatplay.cli export "$MINE/train/tangram_mined/study/checkpoints/last.ckpt" "$MODEL"
fi
echo "== free play and the agreement table (flatplay agreement)"
"$PY" -m flatplay.cli agreement --config configs/compare/tangram_mined.yaml --doc docs/hard_negatives.md "$@"
