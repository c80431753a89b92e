#!/usr/bin/env bash
# Create .venv (if missing) and install flatplay into it: `bash scripts/setup.sh` installs what the
# library and the demo need (pyproject's dependencies); `bash scripts/setup.sh dev` adds the test
# extras (pytest, hypothesis, selenium, Ray: scripts/test.sh asks for them).
# torch is capped at 2.14.1 / torchvision 0.29.1 so that pip takes the builds this machine carries.
# The install is editable, so code changes need no reinstall: pip runs only when .venv is new,
# pyproject.toml or this script changed since the last successful install, or the extras asked for
# were not installed (the stamp file .venv/.flatplay-setup holds the hash and the extras; a dev
# install serves the demo too). FLATPLAY_REINSTALL=1 forces pip.
set -euo pipefail
cd "$(dirname "$0")/.."
extras=${1:-}
case "$extras" in
  ""|dev) ;;
  *) echo "setup: unknown extras '$extras' (give none, for the demo, or 'dev', for the tests)" >&2; exit 2 ;;
esac
stamp=.venv/.flatplay-setup
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
have="" have_extras=""
[ -f "$stamp" ] && read -r have have_extras < "$stamp" || true
if [ "${FLATPLAY_REINSTALL:-0}" != 1 ] && [ -x .venv/bin/python ] && [ "${have:-}" = "$want" ] \
   && { [ -z "$extras" ] || [ "${have_extras:-}" = "$extras" ]; }; then
  exit 0
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
rm -f "$stamp"
log=$(mktemp)
target="."
[ -n "$extras" ] && target=".[$extras]"
if ! .venv/bin/pip install -q "torch<=2.14.1" "torchvision<=0.29.1" -e "$target" >"$log" 2>&1; then
  grep -v "is ignored: it is neither" "$log" >&2; rm -f "$log"; echo "setup: pip install failed" >&2; exit 1
fi
rm -f "$log"
echo "$want $extras" > "$stamp.tmp" && mv "$stamp.tmp" "$stamp"
