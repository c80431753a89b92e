#!/usr/bin/env bash
# The GPU checks of issue 15 as one prepared command for a CUDA machine: a lent device machine of
# this workplace (PyTorch there, no registry) or any machine with CUDA and flatplay's dependencies.
#
#   bash scripts/gpu_check.sh --fetch   # here, where pip reaches a registry: put the wheels that the
#                                       # device image lacks (open_clip, gymnasium, jsonargparse, ...)
#                                       # into .whl/ (about 3.5 MB, git-ignored; carry it)
#   bash scripts/gpu_check.sh           # there: install .whl/ (if any) into /tmp/site, then check
#   bash scripts/gpu_check.sh --tiny    # every step on tiny sizes (the test suite runs this on a CPU,
#                                       # with GPU_CHECK_DEVICE=cpu standing in for cuda)
#
# The checks, each under its own time limit, all output also in $OUT/log.txt (OUT defaults to
# runs/gpu_check): the device (nvidia-smi, torch); tests/bench/gpu.py --json $OUT/gpu.json (FLOPs,
# host render rate, ViT-B/32 and ViT-L/14 images/s in fp32/bf16/fp16 against the device's peak, a
# 20-step Tangram free play with ViT-L/14 and what overlap buys; about 5 minutes on an H100);
# `flatplay score --device cuda` on a render; a 10-step `flatplay plan` of the demo on cuda next to the
# same 10 steps on the CPU (GPU float sums may pick other elites, so both top classes are printed).
# Without CUDA the bench's CPU part runs, the rest is skipped with a line, and the exit status is 0.
# On the device tool: run with carry [".whl"] and timeout_s 540, e.g.
#   command: "OUT=$OUT PYTHONUNBUFFERED=1 bash scripts/gpu_check.sh"
set -uo pipefail
cd "$(dirname "$0")/.."
WHEELS=(open_clip_torch==4.3.0 ftfy==6.3.1 wcwidth==0.9.6 gymnasium==1.4.0 farama-notifications==0.0.6
        jsonargparse==4.54.0 docstring-parser==0.18.0 typeshed-client==2.15.0)
TINY=0
case "${1:-}" in
  --fetch)
    mkdir -p .whl
    exec python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
      --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
      -d .whl "${WHEELS[@]}" ;;
  --tiny) TINY=1 ;;
  "") ;;
  -h|--help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "gpu_check: unknown argument $1 (--fetch, --tiny)" >&2; exit 2 ;;
esac
OUT=${OUT:-runs/gpu_check}
mkdir -p "$OUT"
LOG=$OUT/log.txt
: > "$LOG"
PY=${PY:-$( [ -x .venv/bin/python ] && echo .venv/bin/python || echo python3 )}
if ls .whl/*.whl >/dev/null 2>&1 && ! "$PY" -c "import open_clip, gymnasium, jsonargparse" 2>/dev/null; then
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .whl/*.whl \
    || { echo "gpu_check: installing .whl/ failed" | tee -a "$LOG" >&2; exit 1; }
  export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH}
fi
export PYTHONPATH=$(pwd)${PYTHONPATH:+:$PYTHONPATH}
status=0
step() {  # LIMIT_S NAME COMMAND...: run one check, its output to the terminal and the log
  local limit=$1 name=$2
  shift 2
  echo "== $name" | tee -a "$LOG"
  local t0=$SECONDS
  timeout "$limit" "$@" 2>&1 | tee -a "$LOG"
  local rc=${PIPESTATUS[0]}
  echo "== $name: exit $rc, $((SECONDS - t0)) s" | tee -a "$LOG"
  [ "$rc" -eq 0 ] || status=1
}
if [ "$TINY" -eq 1 ]; then export FLATPLAY_BENCH_TINY=1; fi
step 60 device sh -c "nvidia-smi -L 2>/dev/null || echo 'nvidia-smi: not here'; $PY -c \"import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), torch.cuda.get_device_name(0) if torch.cuda.is_available() else '')\""
step 420 "tests/bench/gpu.py" "$PY" tests/bench/gpu.py --json "$OUT/gpu.json"
DEV=${GPU_CHECK_DEVICE:-cuda}
if [ "$DEV" != cpu ] && ! "$PY" -c "import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)"; then
  echo "gpu_check: CUDA is not available here: flatplay score/plan --device $DEV skipped" | tee -a "$LOG"
  exit "$status"
fi
"$PY" - "$OUT/render.png" <<'EOF'
import sys

import numpy as np
from PIL import Image

from flatplay.envs import make_core

core = make_core("shapegrid")
Image.fromarray(core.render(core.reset(np.random.default_rng(0), 1))[0]).save(sys.argv[1])
EOF
step 120 "flatplay score --device $DEV" "$PY" -m flatplay.cli score builtin:digits "$OUT/render.png" --device "$DEV"
STEPS=$([ "$TINY" -eq 1 ] && echo 2 || echo 10)
DEVICES=("$DEV")
[ "$DEV" = cpu ] || DEVICES+=(cpu)  # the same steps on the CPU, for comparison
for dev in "${DEVICES[@]}"; do
  step 180 "flatplay plan on $dev" "$PY" -m flatplay.cli plan --config configs/plan/demo.yaml --out "$OUT/plan_${dev/:/_}" \
    --reward.semantics.device "$dev" --run.max_steps "$STEPS" --run.judge false
done
exit "$status"
