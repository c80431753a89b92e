# Section 3.5.1 "Effect of Regularization Strengths" (Figs. 3.22-3.24) as a sweep: Tangram free play
# with builtin:tangram and the semantics reward alone, over the text-baseline strength alpha_l and the
# image-baseline strength beta_i of the regularized similarity (2.22), {0, 0.3, 0.5}^2, 10 seeds each.
# The text baseline l_b is "A white canvas" (Table C.1), the image baseline i_b the episode's first
# observation. Everything else is the shipped Tangram demo (configs/plan/demo_tangram.yaml: horizon 8,
# 64 trajectories, 100 steps, tau 0.01), so (0, 0) is exactly `flatplay demo --env tangram`.
#   flatplay sweep --config configs/sweep/section35_regularization.yaml --workers 2 --out runs/sweep/section35_regularization
# (scripts/section35_study.sh runs it with the other Section 3.4/3.5 studies and writes docs/section35.md;
# add --executor ray [--address auto] to run the same sweep on a Ray cluster)
title: "Section 3.5.1: regularization strengths alpha_l x beta_i, builtin:tangram"
base: configs/plan/demo_tangram.yaml
overrides:
  run.animation_frames: 10       # keep the run directories small
  reward.semantics.params.baseline: A white canvas
axes:
  - {key: reward.semantics.params.alpha_l, values: [0.0, 0.3, 0.5]}
  - {key: reward.semantics.params.beta_i, values: [0.0, 0.3, 0.5]}
seeds: 0-9
metrics: [reward, top_prob, judge.agreed, judge.score, entropy]
best: [{metric: judge.agreed}, {metric: judge.score}]
resources: {cpus: 1, gpus: 0}
