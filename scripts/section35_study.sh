#!/usr/bin/env bash
# Regenerate docs/section35.md: the thesis's reward studies (Sections 3.4.2, 3.4.3, 3.5.1, 3.5.2) as
# judged sweeps of free play (issue 22), with flatplay sweep and flatplay compare.
#   1. configs/sweep/section35_regularization.yaml: alpha_l x beta_i in {0, 0.3, 0.5}^2 on Tangram (90 runs);
#   2. configs/sweep/section35_temperature.yaml: tau in 0.003 ... 0.1 on Tangram (40 runs);
#   3. configs/sweep/section35_categories.yaml: 3, 6, 11 categories, 11 + 11 nonsense labels (40 runs);
#   4. configs/sweep/section35_rair_tangram.yaml, section35_rair_shapegrid.yaml: RaIR weight lambda in
#      {0, 0.5, 1, 2} on both envs (40 runs each);
#   5. configs/compare/section35_noise.yaml: reward noise along random rollouts at the settings of 2 and 3;
#   6. docs/section35.md (+ docs/section35_*.png): tables, heatmaps and montages from the run
#      directories (scripts/section35_report.py: every run judged by the env's judge, plan.sweep.judged).
# SWEEPS_ONLY=1 plays and compares without writing the page.
# Every sweep runs with --resume: a rerun (or a run after an interruption) only plays what is missing.
# The hand-written section '## What it shows' of docs/section35.md is kept across reruns.
# Sized for 2 CPU cores: WORKERS (default 2) local workers under nice -n 10, one torch thread each.
# EXECUTOR=ray runs the same sweeps on Ray (ADDRESS=auto for a cluster); the configs are unchanged.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
WORKERS=${WORKERS:-2}
EXECUTOR=${EXECUTOR:-local}
OUT=${OUT:-runs/sweep}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
STUDIES="section35_regularization section35_temperature section35_categories section35_rair_tangram section35_rair_shapegrid"
mkdir -p "$OUT"
CPU="$(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2 | xargs || true), $(getconf _NPROCESSORS_ONLN) cores"
finished() { if [[ -d "$OUT/$1" ]]; then find "$OUT/$1" -name summary.json | wc -l; else echo 0; fi; }
sweep() {  # sweep NAME: run configs/sweep/NAME.yaml into $OUT/NAME, resuming; log its wall time
  local name=$1; shift
  local args=(--config "configs/sweep/$name.yaml" --out "$OUT/$name" --resume --progress false --executor "$EXECUTOR")
  if [[ "$EXECUTOR" == local ]]; then args+=(--workers "$WORKERS"); fi
  if [[ -n "${ADDRESS:-}" ]]; then args+=(--address "$ADDRESS"); fi
  local before start
  before=$(finished "$name"); start=$SECONDS
  nice -n 10 $PY -m flatplay.cli sweep "${args[@]}" "$@" || echo "sweep $name: some runs failed (see $OUT/$name/sweep.csv)"
  printf '{"study": "%s", "played": %d, "seconds": %d, "workers": %s, "executor": "%s", "at": "%s", "cpu": "%s"}\n' \
    "$name" "$(( $(finished "$name") - before ))" "$(( SECONDS - start ))" "$WORKERS" "$EXECUTOR" \
    "$(date -u +%FT%TZ)" "$CPU" >> "$OUT/section35_timing.jsonl"
}

for s in $STUDIES; do sweep "$s"; done
nice -n 10 $PY -m flatplay.cli compare --config configs/compare/section35_noise.yaml --out runs/compare/section35_noise
if [[ -z "${SWEEPS_ONLY:-}" ]]; then
  $PY scripts/section35_report.py --sweeps "$OUT" --noise runs/compare/section35_noise --doc docs/section35.md
fi
