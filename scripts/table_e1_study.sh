#!/usr/bin/env bash
# Regenerate the Table E.1 study end to end (Appendix E, Section 3.4.7):
#   1. train flatnet classifiers (compact arch, bundled digits registered to the default ShapeGridWorld)
#      for lambda (the entropy-regularization strength kappa of (3.2)) in 0, 0.2, ..., 1.0, each with
#      0 and 10000 uniform-labelled random arrangements (configs/train/flatnet_15.yaml + overrides);
#   2. compare them: flatplay compare --config configs/compare/table_e1.yaml;
#   3. write the results table to docs/table_e1.md.
# Trained checkpoints are kept (runs/table_e1/...); a rerun trains only what is missing (FORCE=1 retrains).
# The hand-written section '## What it shows' of docs/table_e1.md is kept across reruns.
# Sized for 2 CPU cores: EPOCHS (default 6) epochs each; THREADS (default 1) torch threads.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
EPOCHS=${EPOCHS:-6}
export OMP_NUM_THREADS=${THREADS:-1} MKL_NUM_THREADS=${THREADS:-1}
LAMBDAS="0.0 0.2 0.4 0.6 0.8 1.0"
RANDOM_SIZES="0 10000"

for r in $RANDOM_SIZES; do
  for l in $LAMBDAS; do
    name="flatnet_l${l}_r${r}"
    ckpt="runs/table_e1/${name}/study/checkpoints/last.ckpt"
    if [[ -f "$ckpt" && -z "${FORCE:-}" ]]; then echo "have $ckpt"; continue; fi
    echo "train $name (lambda $l, random $r, $EPOCHS epochs)"
    rm -rf "runs/table_e1/${name}/study"
    $PY -m train.cli fit --config configs/train/flatnet_15.yaml \
      --model.init_args.arch compact --model.init_args.kappa "$l" --data.init_args.random_size "$r" \
      --trainer.max_epochs "$EPOCHS" --trainer.enable_progress_bar false \
      --trainer.logger.init_args.save_dir runs/table_e1 --trainer.logger.init_args.name "$name" \
      --trainer.logger.init_args.version study
  done
done

$PY -m flatplay.cli compare --config configs/compare/table_e1.yaml --out runs/compare/table_e1
$PY - <<'PY'
"""docs/table_e1.md: the results table and the effect of each factor, from runs/compare/table_e1."""
import json, re, shutil
from pathlib import Path
import numpy as np
from flatplay import atomic
from plan.compare import report

doc = json.load(open("runs/compare/table_e1/metrics.json"))
rows = []
for m in doc["models"]:
    lam, r = map(float, re.match(r"lambda ([\d.]+), R (\d+)", m["label"]).groups())
    rows.append((lam, int(r), m))
keys = {"FP entropy": lambda m: m["false_positive"]["entropy"]["mean"],
        "TP entropy": lambda m: m["true_positive"]["entropy"]["mean"],
        "TP accuracy": lambda m: m["true_positive"]["accuracy"]["mean"],
        "gap FP-TP": lambda m: m["gap"]["mean"],
        "roughness": lambda m: m["noise"]["roughness"]["mean"],
        "flip rate": lambda m: m["noise"]["flip_rate"]["mean"],
        "pref. entropy": lambda m: m["class_preference"]["entropy"]}
effects = ["| metric | corr. with lambda (R 0) | corr. with lambda (R 10000) | mean R 10000 - R 0 |", "|---|---|---|---|"]
for k, f in keys.items():
    cells = []
    for r in (0, 10000):
        sel = [(lam, f(m)) for lam, rr, m in rows if rr == r]
        x, y = np.array(sel).T
        cells.append(f"{np.corrcoef(x, y)[0, 1]:+.2f}" if np.std(y) > 0 else "-")
    pairs = {(lam, rr): f(m) for lam, rr, m in rows}
    diff = np.mean([pairs[(lam, 10000)] - pairs[(lam, 0)] for lam, rr, _ in rows if rr == 0 and (lam, 10000) in pairs])
    effects.append(f"| {k} | {cells[0]} | {cells[1]} | {diff:+.3f} |")
smp = doc["samples"]
text = f"""# Table E.1 study: entropy regularization and random data

Regenerate with `bash scripts/table_e1_study.sh` (trains 12 compact flatnets on the bundled digits,
then `flatplay compare --config configs/compare/table_e1.yaml --out runs/compare/table_e1`).
Samples: {smp['n_random_drawn']} random arrangements (false positives), {smp['n_true_drawn']} held-out
registered digits (true positives), {len(smp['rollout_starts'])} random rollouts of {smp['rollout_steps']} steps
(one pixel, one cell per step). Entropies are normalised (1 = uniform); brackets are 95% bootstrap intervals.
Full report with plots: `runs/compare/table_e1/report.md`.

![FP vs TP entropy (Fig. 3.15)](table_e1_fp_tp.png)
![Entropy along random rollouts (Fig. E.1/E.2)](table_e1_trajectories.png)

## Results

{report.results_table(doc)}
## Resolution (Fig. 3.1): accuracy / mean top probability per grid size

{report.resolution_table(doc)}
## Effect of each factor

{chr(10).join(effects)}
"""
for src, dst in (("fp_vs_tp.png", "table_e1_fp_tp.png"), ("entropy_trajectories.png", "table_e1_trajectories.png")):
    shutil.copyfile(Path("runs/compare/table_e1") / src, Path("docs") / dst)
old = Path("docs/table_e1.md").read_text() if Path("docs/table_e1.md").exists() else ""
notes = old[old.find("## What it shows"):] if "## What it shows" in old else ""  # hand-written, kept
atomic.write_text("docs/table_e1.md", text + ("\n" + notes if notes else ""))
print("wrote docs/table_e1.md")
PY
