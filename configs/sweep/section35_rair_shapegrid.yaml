# Section 3.5.2 "Effect of RaIR" on ShapeGridWorld (Figs. 3.28-3.29): semantics entropy with
# builtin:digits + lambda * RaIR, lambda in {0, 0.5, 1, 2}, 10 seeds each. The shipped demo
# (configs/plan/demo.yaml) ramps RaIR in from step 30 to 60 (semantics first, then regularity); the
# sweep keeps that schedule and varies where it ends, so lambda 1 is exactly `flatplay demo` (since
# 21 December; lambda 0.5 was the demo before, when these runs were made) and lambda 0 is semantics alone. The thesis: neater "with fewer random pixels", no more expressive;
# measured here as stray pixels (flatplay ShapeGridCore.stray_cells) and agreement.
#   flatplay sweep --config configs/sweep/section35_rair_shapegrid.yaml --workers 2 --out runs/sweep/section35_rair_shapegrid
# (scripts/section35_study.sh; add --executor ray [--address auto] to run it on a Ray cluster)
title: "Section 3.5.2: RaIR weight lambda on ShapeGridWorld, builtin:digits"
base: configs/plan/demo.yaml
overrides:
  run.animation_frames: 10
axes:
  - name: lambda
    values:
      - {label: "0.5", reward.regularity.weight: 0.5, reward.regularity.schedule.end: 0.5}
      - {label: "0", reward.regularity.weight: 0.0, reward.regularity.schedule.end: 0.0}
      - {label: "1", reward.regularity.weight: 1.0, reward.regularity.schedule.end: 1.0}
      - {label: "2", reward.regularity.weight: 2.0, reward.regularity.schedule.end: 2.0}
seeds: 0-9
metrics: [reward, top_prob, judge.agreed, judge.score, rair]
best: [{metric: judge.agreed}, {metric: judge.score}]
resources: {cpus: 1, gpus: 0}
