# Section 3.4.2 "Effect of the Number of Creative Possibilities" (Fig. 3.7) in free play, and the
# redundant (nonsense) labels of Chapter 4: Tangram with builtin:tangram and the semantics reward
# alone over nested subsets of the model's 11 categories (3 and 6 of them, and all 11) and all 11 plus
# 11 nonsense labels (the entropy is taken over the 11; the mass of the nonsense labels counts as
# "no information", flatplay.rewards.semantics), 10 seeds each. The judge always judges against the
# whole figure library, so a creation agrees when the judge recognizes the model's top class.
# Everything else is the shipped Tangram demo (configs/plan/demo_tangram.yaml); "11" is exactly
# `flatplay demo --env tangram`. Reward noise along random rollouts: configs/compare/section35_noise.yaml.
#   flatplay sweep --config configs/sweep/section35_categories.yaml --workers 2 --out runs/sweep/section35_categories
# (scripts/section35_study.sh; add --executor ray [--address auto] to run it on a Ray cluster)
title: "Section 3.4.2: the number of categories and redundant labels, builtin:tangram"
base: configs/plan/demo_tangram.yaml
overrides:
  run.animation_frames: 10
axes:
  - name: categories
    values:
      - {label: "11", reward.semantics.categories: null}       # the demo: the model's own 11
      - {label: "3", reward.semantics.categories: [house, bird, boat]}
      - {label: "6", reward.semantics.categories: [house, bird, boat, tree, fish, cat]}
      - {label: "11+11 nonsense", reward.semantics.categories: null, reward.semantics.params.redundant_labels: 11}
seeds: 0-9
metrics: [reward, top_prob, judge.agreed, judge.score, entropy]
best: [{metric: judge.agreed}, {metric: judge.score}]
resources: {cpus: 1, gpus: 0}
