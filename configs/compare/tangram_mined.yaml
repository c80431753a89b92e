# Hard negatives mined from free play (docs/hard_negatives.md, scripts/hard_negatives_study.sh):
# builtin:tangram against the same recipe trained with the states where builtin:tangram was fooled in
# 40 free-play runs of its own (seeds 100-139; configs/train/tangram_mined.yaml), 10 seeds each of the
# Tangram demo's free play, judged by the silhouette judge. Run by:
#   flatplay agreement --config configs/compare/tangram_mined.yaml --doc docs/hard_negatives.md
out: runs/hard_negatives
seeds: 0-9
fooled_prob: 0.9
bootstrap: {n: 1000, level: 0.95, seed: 0}
envs:
  - name: tangram
    title: Tangram (7 pieces, the default env)
    plan: configs/plan/demo_tangram.yaml  # `flatplay demo --env tangram`: semantics only, 100 steps
    overrides: {}
    models:
      - id: finetuned
        label: "builtin:tangram"
        scorer: builtin:tangram
      - id: mined
        label: "+ mined false positives"      # builtin:tangram's recipe + its free-play false positives
        scorer: runs/mine/tangram_mined.safetensors
