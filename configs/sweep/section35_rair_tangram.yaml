# Section 3.5.2 "Effect of RaIR" on Tangram (Figs. 3.25-3.27): the complete reward (2.29), semantics
# entropy with builtin:tangram + lambda * RaIR, lambda in {0, 0.5, 1, 2} from the first step, 10 seeds
# each. RaIR as in Table C.2 for Tangram (precision 28, all 23 corners as entities, normalised), the
# settings of the agreement study's tangram_rair block (configs/compare/recognizability.yaml), so
# lambda 1 replays that block's builtin:tangram runs. Everything else is the shipped Tangram demo.
#   flatplay sweep --config configs/sweep/section35_rair_tangram.yaml --workers 2 --out runs/sweep/section35_rair_tangram
# (scripts/section35_study.sh; add --executor ray [--address auto] to run it on a Ray cluster)
title: "Section 3.5.2: RaIR weight lambda on Tangram, builtin:tangram"
base: configs/plan/demo_tangram.yaml
overrides:
  run.animation_frames: 10
  reward.regularity.params: {precision: 28, granularity: 1, bidirectional: false, normalize: true, entities: vertices}
axes:
  - {key: reward.regularity.weight, name: lambda, values: [0.0, 0.5, 1.0, 2.0]}
seeds: 0-9
metrics: [reward, top_prob, judge.agreed, judge.score, rair]
best: [{metric: judge.agreed}, {metric: judge.score}]
resources: {cpus: 1, gpus: 0}
