#!/usr/bin/env bash
# Regenerate the agreement study of docs/recognizability.md (issue 12, Section 3): for each env the
# shipped (regularized) reward model against an unregularized one, 10 seeds each of free play with the
# same plan config, judged by flatplay/judges/.
#   1. ShapeGridWorld's unregularized model: configs/train/digits_unregularized.yaml (builtin:digits'
#      config with lambda 0, no random arrangements, no scrambled digits), trained into
#      runs/recognizability/train/ and exported to runs/recognizability/digits_unregularized.safetensors
#      (skipped when that file exists; FORCE=1 retrains). About 2 minutes on two CPU cores.
#   2. flatplay agreement --config configs/compare/recognizability.yaml --doc docs/recognizability.md:
#      the runs (runs/recognizability/<env>/<model>/seed_K; runs that finished before are kept, so a
#      rerun after an interruption plays only what is missing: delete runs/recognizability/<env> to
#      replay), the tables, the montages (docs/recognizability_<env>.png) and the generated sections of
#      docs/recognizability.md (the hand-written text around them is kept).
# Extra arguments go to flatplay agreement, e.g. --only shapegrid. One torch thread per run (the runs
# are reproducible bit for bit on the same machine kind).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
OUT=runs/recognizability
MODEL=$OUT/digits_unregularized.safetensors
if [[ ! -f $MODEL || -n ${FORCE:-} ]]; then
  echo "== train the unregularized digits model (configs/train/digits_unregularized.yaml)"
  rm -rf "$OUT/train/digits_unregularized"
  "$PY" -m flatplay.cli train --config configs/train/digits_unregularized.yaml \
    --trainer.logger.init_args.save_dir "$OUT/train" --trainer.logger.init_args.version study \
    --trainer.enable_progress_bar false --trainer.enable_model_summary false
  "$PY" -m flatplay.cli export "$OUT/train/digits_unregularized/study/checkpoints/last.ckpt" "$MODEL"
fi
echo "== free play and the agreement tables (flatplay agreement)"
"$PY" -m flatplay.cli agreement --config configs/compare/recognizability.yaml --doc docs/recognizability.md "$@"
