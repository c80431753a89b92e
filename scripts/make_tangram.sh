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
# differs from the shipped file. Both stages take about 4 minutes of CPU on one core together.
#
# Deterministic like scripts/make_builtin.sh: thread counts fixed here, and trainer.deterministic +
# threads: 1 + seed_everything in the configs (one torch thread, seeded generators, deterministic
# algorithms), so a rebuild on the same machine kind is byte-identical to the shipped files.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=runs/builtin
INSTALL=0
CHECK=0
while [ $# -gt 0 ]; do
  case "$1" in
    --install) INSTALL=1 ;;
    --check) CHECK=1 ;;
    --out) OUT=$2; shift ;;
    -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "make_tangram: unknown argument $1 (--install, --check, --out DIR)" >&2; exit 2 ;;
  esac
  shift
done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONHASHSEED=0
export TIMEFORMAT="  time: wall %R s, CPU %U s user + %S s system"
ROOT=$(pwd)
case "$PY" in /*) ;; *) PY=$ROOT/$PY ;; esac
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
status=0

held_out() {  # the numbers of `flatplay train validate` on stdin, one line
  "$PY" -c '
import re, sys
text = sys.stdin.read()
found = dict(re.findall(r"(val/\w+)\s+[│|]?\s*([-0-9.eE]+)", text))
names = [("val/tp_acc", "accuracy"), ("val/tp_entropy", "TP entropy"), ("val/fp_entropy", "FP entropy"),
         ("val/fp_top_prob", "FP top prob")]
if all(k in found for k, _ in names):
    print("  held-out: " + ", ".join(f"{label} {float(found[k]):.3f}" for k, label in names))
else:
    sys.stdout.write(text)'
}

build() {  # NAME CONFIG [extra train args...]; runs in OUT, so paths given relative to OUT (stage 1's
  # export for stage 2) are recorded in the metadata as the same string wherever OUT is
  local NAME=$1 REL=$2 CONFIG=$ROOT/$2
  shift 2
  local SHIPPED=$ROOT/flatplay/scorers/builtin/$NAME.safetensors NEW=$OUT/$NAME.safetensors CKPT
  rm -rf "${OUT:?}/$NAME"
  echo "== builtin:$NAME from $REL $*"
  cd "$OUT"
  time "$PY" -m flatplay.cli train --config "$CONFIG" "$@" --trainer.logger.init_args.save_dir "$OUT/$NAME" \
    --trainer.enable_progress_bar false --trainer.enable_model_summary false
  CKPT=$(ls "$OUT/$NAME"/*/version_*/checkpoints/last.ckpt | tail -n 1)
  "$PY" -m flatplay.cli export "$CKPT" "$NEW"
  "$PY" -m flatplay.cli train validate --config "$CONFIG" "$@" --ckpt_path "$CKPT" --trainer.logger false \
    --trainer.default_root_dir "$OUT/$NAME" --trainer.enable_progress_bar false \
    --trainer.enable_model_summary false 2>&1 | held_out
  cd "$ROOT"
  if [ ! -f "$SHIPPED" ]; then
    echo "builtin:$NAME: no shipped file $SHIPPED yet"
    same=1
  elif cmp -s "$NEW" "$SHIPPED"; then
    echo "builtin:$NAME: identical to $SHIPPED ($(wc -c < "$NEW") bytes)"
    same=0
  else
    same=1
    "$PY" - "$NEW" "$SHIPPED" <<'PYEOF'
import sys

import numpy as np

from flatplay.envs import make_core
from flatplay.figures import figure_names, figure_state
from flatplay.rewards.semantics import SemanticsReward
from flatplay.scorers import load_scorer

new, old = (SemanticsReward(load_scorer(p)) for p in sys.argv[1:3])
core = make_core("tangram")
sets = {"random arrangements": core.render(core.reset(np.random.default_rng(0), 500)),
        "library figures": core.render(np.stack([figure_state(n, core) for n in figure_names()]))}
print(f"builtin: {sys.argv[1]} differs from {sys.argv[2]}")
for label, images in sets.items():
    p, q = new.evaluate(None, images)["probs"], old.evaluate(None, images)["probs"]
    print(f"  {label} ({len(images)}): max |p_new - p_shipped| {np.abs(p - q).max():.4f}, "
          f"top class agrees on {np.mean(p.argmax(1) == q.argmax(1)):.1%}")
PYEOF
  fi
  if [ "$same" -ne 0 ]; then
    if [ "$INSTALL" -eq 1 ]; then
      cp "$NEW" "$SHIPPED.tmp" && mv "$SHIPPED.tmp" "$SHIPPED"
      echo "builtin:$NAME: installed $NEW as $SHIPPED"
    else
      status=1
      echo "builtin:$NAME: not installed (bash scripts/make_tangram.sh --install replaces the shipped files)"
    fi
  fi
}

time {
  build tangram-base configs/train/tangram_base.yaml
  build tangram configs/train/tangram_builtin.yaml --model.model tangram-base.safetensors  # stage 1's rebuild
  echo "== both stages (training, export, validation, comparison):"
}
if [ "$CHECK" -eq 1 ]; then exit "$status"; fi
