# Temperature sweep for a CLIP reward (Section 3.4.3, Fig. 3.8 and 3.13): the same CLIP scorer at
# tau = 0.005 ... 0.1 on Tangram, with the categories of Section C.1.1. The thesis finds 0.01-0.02 best:
# lower adds noise (rougher rollouts, more flips), higher flattens everything (FP and TP entropy -> 1).
# The spec needs local weights (no download): pass your own, e.g.
#   flatplay compare --config configs/compare/clip_temperature.yaml \
#     --models.0.spec openclip:ViT-L-14:/path/to/open_clip_pytorch_model.bin ... --out runs/compare/clip_tau
# or replace `spec` in the first entry below: the others refer to it by YAML anchor (&clip / *clip),
# and so they do to its categories and prompts.
env: {name: tangram, params: {}}
models:
  - spec: &clip openclip:ViT-L-14:openai    # Section 2.2.1: ViT-L/14
    label: "tau 0.005"
    categories: &categories ["house", "bird", "tree", "horse", "rabbit", "goat", "shirt", "chair", "swan", "goose", "camel", "teapot", "hammer", "boot", "key", "gun", "apple", "car", "guitar", "flower", "heart"]
    reward: {tau: 0.005, prompts: &prompts {prefix: "a tangram of a ", suffix: ""}}
  - {spec: *clip, label: "tau 0.01", categories: *categories, reward: {tau: 0.01, prompts: *prompts}}
  - {spec: *clip, label: "tau 0.0125", categories: *categories, reward: {tau: 0.0125, prompts: *prompts}}
  - {spec: *clip, label: "tau 0.015", categories: *categories, reward: {tau: 0.015, prompts: *prompts}}
  - {spec: *clip, label: "tau 0.02", categories: *categories, reward: {tau: 0.02, prompts: *prompts}}
  - {spec: *clip, label: "tau 0.05", categories: *categories, reward: {tau: 0.05, prompts: *prompts}}
  - {spec: *clip, label: "tau 0.1", categories: *categories, reward: {tau: 0.1, prompts: *prompts}}
samples: {n_random: 200, n_true: 20, n_rollouts: 10, rollout_steps: 100}
bootstrap: {n: 1000, level: 0.95}
seed: 0
title: "CLIP temperature sweep (Section 3.4.3)"
