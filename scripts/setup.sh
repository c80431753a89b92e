#!/usr/bin/env bash
# Create .venv (if missing) and install flatplay with its test dependencies into it.
# torch is capped at 2.14.1 / torchvision 0.29.1 so that pip takes the builds this machine carries.
# The install is editable, so code changes need no reinstall: pip runs only when .venv is new or
# pyproject.toml or this script changed since the last successful install (the stamp file
# .venv/.flatplay-setup holds their hash). FLATPLAY_REINSTALL=1 forces pip.
set -euo pipefail
cd "$(dirname "$0")/.."
stamp=.venv/.flatplay-setup
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
if [ "${FLATPLAY_REINSTALL:-0}" != 1 ] && [ -x .venv/bin/python ] && [ "$(cat "$stamp" 2>/dev/null)" = "$want" ]; then
  exit 0
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
rm -f "$stamp"
log=$(mktemp)
if ! .venv/bin/pip install -q "torch<=2.14.1" "torchvision<=0.29.1" -e ".[dev]" >"$log" 2>&1; then
  grep -v "is ignored: it is neither" "$log" >&2; rm -f "$log"; echo "setup: pip install failed" >&2; exit 1
fi
rm -f "$log"
echo "$want" > "$stamp.tmp" && mv "$stamp.tmp" "$stamp"
