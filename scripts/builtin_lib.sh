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
export TIMEFORMAT="  time: wall %R s, CPU %U s user + %S s system"
ROOT=$(pwd)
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
# print the held-out numbers and the time, then "identical" or how the rebuild differs; install it
# with --install, else set status=1. CONFIG is relative to the repository root. Training, export and
# validation run in OUT, so paths in the extra arguments relative to OUT (stage 1's export for
# tangram's stage 2) are recorded in the metadata as the same string wherever OUT is.
# INSTALL_HINT (optional): what the "not installed" line suggests.
build() {
  local NAME=$1 REL=$2 CONFIG=$ROOT/$2
  shift 2
  local SHIPPED=flatplay/scorers/builtin/$NAME.safetensors NEW=$OUT/$NAME.safetensors CKPT same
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
  if [ ! -f "$SHIPPED" ]; then
    echo "builtin:$NAME: no shipped file $SHIPPED yet"
    same=1
  elif cmp -s "$NEW" "$SHIPPED"; then
    echo "builtin:$NAME: identical to $SHIPPED ($(wc -c < "$NEW") bytes)"
    same=0
  else
    same=1
    "$PY" scripts/builtin_compare.py diff "$NEW" "$SHIPPED"
  fi
  if [ "$same" -ne 0 ]; then
    if [ "$INSTALL" -eq 1 ]; then
      cp "$NEW" "$SHIPPED.tmp" && mv "$SHIPPED.tmp" "$SHIPPED"
      echo "builtin:$NAME: installed $NEW as $SHIPPED"
    else
      status=1
      echo "builtin:$NAME: not installed (${INSTALL_HINT:-bash scripts/make_builtin.sh --install $NAME replaces the shipped file})"
    fi
  fi
}
