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
# numbers (`flatplay train validate`: accuracy, TP entropy, FP entropy), then say "identical" or how
# the rebuild differs (max |probability difference| and top-class agreement on a fixed image set:
# 1000 random arrangements and every labelled image of the training source, rendered with the
# model's own grid). builtin:digits takes about 1.5 minutes on two CPU cores.
#
# Deterministic: the thread counts are fixed here (whatever the caller's OMP_NUM_THREADS) and in the
# training code (trainer.deterministic: true in the config pins torch to one thread, seeds every
# generator and turns on torch.use_deterministic_algorithms), so a rebuild on the same machine kind
# (CPU, these torch/numpy builds) is byte-identical to the shipped file.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=runs/builtin
INSTALL=0
CHECK=0
NAMES=()
while [ $# -gt 0 ]; do
  case "$1" in
    --install) INSTALL=1 ;;
    --check) CHECK=1 ;;
    --out) OUT=$2; shift ;;
    -h|--help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "make_builtin: unknown option $1 (--install, --check, --out DIR, NAME ...)" >&2; exit 2 ;;
    *) NAMES+=("$1") ;;
  esac
  shift
done
if [ ${#NAMES[@]} -eq 0 ]; then
  for f in flatplay/scorers/builtin/*.safetensors; do NAMES+=("$(basename "$f" .safetensors)"); done
fi
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONHASHSEED=0
mkdir -p "$OUT"
status=0
# The two Tangram models are built in two stages (stage 2 starts from stage 1): scripts/make_tangram.sh.
TANGRAM=0
SINGLE=()
for NAME in "${NAMES[@]}"; do
  case "$NAME" in tangram|tangram-base) TANGRAM=1 ;; *) SINGLE+=("$NAME") ;; esac
done
if [ $TANGRAM -eq 1 ]; then
  FLAGS=(--out "$OUT")
  [ $INSTALL -eq 1 ] && FLAGS+=(--install)
  [ $CHECK -eq 1 ] && FLAGS+=(--check)
  PY=$PY bash scripts/make_tangram.sh "${FLAGS[@]}" || status=1
fi
for NAME in "${SINGLE[@]}"; do
  CONFIG=configs/train/${NAME}_builtin.yaml
  SHIPPED=flatplay/scorers/builtin/$NAME.safetensors
  NEW=$OUT/$NAME.safetensors
  [ -f "$CONFIG" ] || { echo "make_builtin: no config $CONFIG for builtin:$NAME" >&2; exit 2; }
  rm -rf "${OUT:?}/$NAME"
  echo "== builtin:$NAME from $CONFIG"
  "$PY" -m flatplay.cli train --config "$CONFIG" --trainer.logger.init_args.save_dir "$OUT/$NAME" \
    --trainer.enable_progress_bar false --trainer.enable_model_summary false
  CKPT=$(ls "$OUT/$NAME"/*/version_*/checkpoints/last.ckpt | tail -n 1)
  "$PY" -m flatplay.cli export "$CKPT" "$NEW"
  "$PY" -m flatplay.cli train validate --config "$CONFIG" --ckpt_path "$CKPT" --trainer.logger false \
    --trainer.default_root_dir "$OUT/$NAME" --trainer.enable_progress_bar false \
    --trainer.enable_model_summary false 2>&1 | "$PY" -c '
import re, sys
text = sys.stdin.read()
found = dict(re.findall(r"(val/\w+)\s+[│|]?\s*([-0-9.eE]+)", text))
names = [("val/tp_acc", "accuracy"), ("val/tp_entropy", "TP entropy"), ("val/fp_entropy", "FP entropy")]
if all(k in found for k, _ in names):
    print("held-out: " + ", ".join(f"{label} {float(found[k]):.3f}" for k, label in names))
else:
    sys.stdout.write(text)'
  if [ ! -f "$SHIPPED" ]; then
    echo "builtin:$NAME: no shipped file $SHIPPED yet"
    same=1
  elif cmp -s "$NEW" "$SHIPPED"; then
    echo "builtin:$NAME: identical to $SHIPPED ($(wc -c < "$NEW") bytes)"
    same=0
  else
    same=1
    "$PY" - "$NEW" "$SHIPPED" <<'EOF'
import sys

import numpy as np

from flatplay.envs import make_core
from flatplay.scorers import load_scorer


def probs(scorer, images):
    z = scorer.logits(images).astype(np.float64)
    z -= z.max(1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(1, keepdims=True)


new, old = load_scorer(sys.argv[1]), load_scorer(sys.argv[2])
render = old.meta.get("render") or {}
if not render:
    print(f"builtin: {sys.argv[1]} differs from {sys.argv[2]} (no render spec to compare outputs on)")
    sys.exit(0)
core = make_core(render["env"], **render.get("params", {}))
sets = {"random arrangements": core.render(core.reset(np.random.default_rng(0), 1000))}
source = (old.meta.get("train_config") or {}).get("data", {}).get("source")
if render["env"] == "shapegrid" and source:
    from flatplay.data.grid import grid_dataset, render_grid

    ds = grid_dataset(source, render.get("params"))
    sets[f"{source} images"] = np.concatenate(list(render_grid(core, ds.cells, ds.values)))
same_arch = new.meta.get("architecture") == old.meta.get("architecture")
print(f"builtin: {sys.argv[1]} differs from {sys.argv[2]}"
      + ("" if same_arch else f" (architecture {new.meta.get('architecture')} vs {old.meta.get('architecture')})"))
for label, images in sets.items():
    p, q = probs(new, images), probs(old, images)
    agree = float(np.mean(p.argmax(1) == q.argmax(1)))
    print(f"  {label} ({len(images)}): max |p_new - p_shipped| {np.abs(p - q).max():.4f}, "
          f"mean {np.abs(p - q).mean():.5f}, top class agrees on {agree:.1%}")
EOF
  fi
  if [ "$same" -ne 0 ]; then
    if [ "$INSTALL" -eq 1 ]; then
      cp "$NEW" "$SHIPPED.tmp" && mv "$SHIPPED.tmp" "$SHIPPED"
      echo "builtin:$NAME: installed $NEW as $SHIPPED"
    else
      status=1
      echo "builtin:$NAME: not installed (bash scripts/make_builtin.sh --install $NAME replaces the shipped file)"
    fi
  fi
done
if [ "$CHECK" -eq 1 ]; then exit "$status"; fi
