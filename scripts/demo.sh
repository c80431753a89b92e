#!/usr/bin/env bash
# Set up the virtual environment with what the demo needs (no test extras: scripts/test.sh adds those)
# and run the main job: free play on ShapeGridWorld with the shipped model builtin:digits (flatplay
# demo). Extra arguments go to `flatplay demo` (e.g. --out DIR --seed 1).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/flatplay demo "$@"
