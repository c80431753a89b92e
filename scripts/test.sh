#!/usr/bin/env bash
# Set up the virtual environment with the test extras (setup.sh dev) and run the test suite (README,
# .ci/run). The slow rebuild check (tests/test_builtin_rebuild.py, marker "rebuild") is left out;
# `bash scripts/test.sh -m rebuild` runs only it (a later -m replaces this one).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh dev
exec .venv/bin/python -m pytest -p no:cacheprovider -m "not rebuild" "$@"
