# Reward noise along random rollouts (Section 3.2.1, Fig. 3.4) for the reward settings of the
# Section 3.4.2/3.4.3 free-play sweeps (configs/sweep/section35_temperature.yaml and
# section35_categories.yaml): builtin:tangram at each temperature tau, and with each category set
# (nested subsets of its 11 categories; all 11 plus 11 or 33 nonsense labels). Also the FP entropy on
# random arrangements and the TP entropy on the library's figures at each setting.
#   flatplay compare --config configs/compare/section35_noise.yaml --out runs/compare/section35_noise
# (scripts/section35_study.sh runs it and puts the numbers into docs/section35.md)
env: {name: tangram, params: {}}
models:
  - {spec: builtin:tangram, label: "tau 0.003", reward: {tau: 0.003}}
  - {spec: builtin:tangram, label: "tau 0.005", reward: {tau: 0.005}}
  - {spec: builtin:tangram, label: "tau 0.01", reward: {tau: 0.01}}       # the demo: 11 categories, tau 0.01
  - {spec: builtin:tangram, label: "tau 0.02", reward: {tau: 0.02}}
  - {spec: builtin:tangram, label: "tau 0.03", reward: {tau: 0.03}}
  - {spec: builtin:tangram, label: "tau 0.1", reward: {tau: 0.1}}
  - {spec: builtin:tangram, label: "3 categories", categories: [house, bird, boat], reward: {tau: 0.01}}
  - {spec: builtin:tangram, label: "6 categories", categories: [house, bird, boat, tree, fish, cat], reward: {tau: 0.01}}
  - {spec: builtin:tangram, label: "11+11 nonsense", reward: {tau: 0.01, redundant_labels: 11}}
  - {spec: builtin:tangram, label: "11+33 nonsense", reward: {tau: 0.01, redundant_labels: 33}}
samples:
  n_random: 300        # random arrangements from the reset distribution (false positives)
  n_true: 11           # the library's figures (true positives)
  n_rollouts: 11       # random rollouts from each library figure (one object moved per step, Fig. 3.4)
  rollout_steps: 100   # as long as a demo run
resolution: {sizes: []}
bootstrap: {n: 1000, level: 0.95}
seed: 0
title: "Section 3.4.2/3.4.3: reward noise of builtin:tangram by temperature and category set"
