# Section 3.4.3 "Effect of Temperature" (Fig. 3.8) in free play: Tangram with builtin:tangram and the
# semantics reward alone, the softmax temperature tau of (2.4) over a log range (steps of about 3x)
# around the model's trained logit scale 100 (tau 0.01, CLIP's default; the thesis finds 0.01-0.02
# best), 10 seeds each. The compare config adds 0.005 and 0.02 (cheap there).
# Everything else is the shipped Tangram demo (configs/plan/demo_tangram.yaml), so tau 0.01 is exactly
# `flatplay demo --env tangram`. The reward noise along random rollouts at the same temperatures is
# configs/compare/section35_noise.yaml.
#   flatplay sweep --config configs/sweep/section35_temperature.yaml --workers 2 --out runs/sweep/section35_temperature
# (scripts/section35_study.sh; add --executor ray [--address auto] to run it on a Ray cluster)
title: "Section 3.4.3: temperature tau, builtin:tangram"
base: configs/plan/demo_tangram.yaml
overrides:
  run.animation_frames: 10
axes:
  - {key: reward.semantics.params.tau, name: tau, values: [0.01, 0.003, 0.03, 0.1]}
seeds: 0-9
metrics: [reward, top_prob, judge.agreed, judge.score, entropy]
best: [{metric: judge.agreed}, {metric: judge.score}]
resources: {cpus: 1, gpus: 0}
