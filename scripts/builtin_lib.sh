# Shared by scripts/make_builtin.sh and scripts/make_tangram.sh (sourced from the repository root, after
# `set -euo pipefail`): the option parsing and `build`, which rebuilds one builtin model and compares it
# with the shipped file. The Python parts (held-out line, comparison) are scripts/builtin_compare.py.
# The thread counts are fixed here, whatever the caller's OMP_NUM_THREADS (see make_builtin.sh).
PY=${PY:-.venv/bin/python}
OUT=runs/builtin
INSTALL=0
CHECK=0
NAMES=()
status=0
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONHASHSEED=0
# The CPU's math, pinned to AVX2 code paths whatever the CPU offers (issue 23): every library that picks
# its kernels by instruction set does so here, and a kernel of another vector width adds up in another
# order, which training grows into other weights. ATen's vectorised ops, oneDNN (convolutions), MKL
# (BLAS; CNR mode AVX2, so its results do not depend on the CPU model), NumPy's dispatched loops and
# OpenCV's (only where the CPU has the features, else OpenCV warns). builtin_compare.py records these
# with every shipped build (flatplay/scorers/builtin/builds.json).
export ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 MKL_CBWR=AVX2 MKL_ENABLE_INSTRUCTIONS=AVX2
export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
OPENCV_CPU_DISABLE=""
for f in avx512f:AVX512-SKX avx512_vnni:AVX512-CLX avx_vnni:AVX_VNNI; do
  if grep -qw "${f%%:*}" /proc/cpuinfo 2>/dev/null; then OPENCV_CPU_DISABLE+="${OPENCV_CPU_DISABLE:+,}${f#*:}"; fi
done
export OPENCV_CPU_DISABLE
export TIMEFORMAT="  time: wall %R s, CPU %U s user + %S s system"
ROOT=$(pwd)
# Relative data paths in the configs (data.source mnist:../shared/data/mnist for builtin:digits) are
# taken from the repository root although `build` trains in OUT (flatplay.data.mnist.resolve_root);
# the configs, and so the shipped metadata, keep the relative name.
export FLATPLAY_DATA_ROOT=$ROOT
case "$PY" in /*) ;; *) PY=$ROOT/$PY ;; esac

usage() {  # the calling script's header comment (line 2 up to the first line that is not a comment)
  sed -n '2,/^[^#]/{/^#/s/^# \{0,1\}//p}' "$0"
}

parse_options() {  # PROG NAMES_OK ARG...: sets INSTALL, CHECK, OUT (made, absolute), NAMES (if NAMES_OK=1)
  local prog=$1 names_ok=$2
  shift 2
  while [ $# -gt 0 ]; do
    case "$1" in
      --install) INSTALL=1 ;;
      --check) CHECK=1 ;;
      --out) OUT=$2; shift ;;
      -h|--help) usage; exit 0 ;;
      *)
        if [ "$names_ok" -eq 1 ] && [ "${1:0:1}" != - ]; then
          NAMES+=("$1")
        elif [ "$names_ok" -eq 1 ]; then
          echo "$prog: unknown option $1 (--install, --check, --out DIR, NAME ...)" >&2; exit 2
        else
          echo "$prog: unknown argument $1 (--install, --check, --out DIR)" >&2; exit 2
        fi ;;
    esac
    shift
  done
  mkdir -p "$OUT"
  OUT=$(cd "$OUT" && pwd)
}

# build NAME CONFIG [extra train args...]: train (logs in OUT/NAME/), export to OUT/NAME.safetensors,
# print the held-out numbers and the time, then "identical" or how the rebuild differs, and whether
# that keeps what flatplay/scorers/builtin/builds.json promises (`check` in builtin_compare.py: byte
# identity on the CPU it was built with, agreement within the measured bound elsewhere); with --install
# a rebuild that is not byte-identical replaces the shipped file and is recorded in builds.json, else a
# broken promise sets status=1. CONFIG is relative to the repository root. Training, export and
# validation run in OUT, so paths in the extra arguments relative to OUT (stage 1's export for
# tangram's stage 2) are recorded in the metadata as the same string wherever OUT is.
# INSTALL_HINT (optional): what the "not installed" line suggests.
build() {
  local NAME=$1 REL=$2 CONFIG=$ROOT/$2
  shift 2
  local SHIPPED=flatplay/scorers/builtin/$NAME.safetensors NEW=$OUT/$NAME.safetensors CKPT
  rm -rf "${OUT:?}/$NAME"
  echo "== builtin:$NAME from $REL${*:+ $*}"
  cd "$OUT"
  time "$PY" -m flatplay.cli train --config "$CONFIG" "$@" --trainer.logger.init_args.save_dir "$OUT/$NAME" \
    --trainer.enable_progress_bar false --trainer.enable_model_summary false
  CKPT=$(ls "$OUT/$NAME"/*/version_*/checkpoints/last.ckpt | tail -n 1)
  "$PY" -m flatplay.cli export "$CKPT" "$NEW"
  "$PY" -m flatplay.cli train validate --config "$CONFIG" "$@" --ckpt_path "$CKPT" --trainer.logger false \
    --trainer.default_root_dir "$OUT/$NAME" --trainer.enable_progress_bar false \
    --trainer.enable_model_summary false 2>&1 | "$PY" "$ROOT/scripts/builtin_compare.py" held-out
  cd "$ROOT"
  local kept=1
  if [ ! -f "$SHIPPED" ]; then
    echo "builtin:$NAME: no shipped file $SHIPPED yet"
    kept=0
  else
    "$PY" scripts/builtin_compare.py check "$NAME" "$NEW" "$SHIPPED" || kept=0
  fi
  if [ "$INSTALL" -eq 1 ]; then
    if ! cmp -s "$NEW" "$SHIPPED" 2>/dev/null; then
      cp "$NEW" "$SHIPPED.tmp" && mv "$SHIPPED.tmp" "$SHIPPED"
      echo "builtin:$NAME: installed $NEW as $SHIPPED"
    fi
    "$PY" scripts/builtin_compare.py record "$NAME" "$SHIPPED"
  elif [ "$kept" -eq 0 ]; then
    status=1
    echo "builtin:$NAME: not installed (${INSTALL_HINT:-bash scripts/make_builtin.sh --install $NAME replaces the shipped file})"
  fi
}
