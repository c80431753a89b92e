#!/usr/bin/env bash
# Regenerate the README's demo numbers and pictures after a retrain (issue 16): runs `flatplay demo`
# for seeds 0-4 into runs/readme/seed_S, judges each run with the independent judge, and writes
# docs/demo_seeds.png (final states captioned with the reward model's and the judge's verdicts),
# docs/demo_rewards.png (seed 0's rewards.png) and docs/demo_numbers.md (the numbers the README
# quotes). Options (scripts/readme_assets.py): --seeds 0-4, --out DIR, --docs DIR, --no-run (redraw).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
exec "$PY" scripts/readme_assets.py "$@"
