# The recognizability study (issue 12, Section 3; docs/recognizability.md): for each env, the shipped
# (regularized) reward model against an unregularized one, 10 seeds each of free play with the same
# plan config (the same planner settings, reward weights and schedules: only the scorer differs),
# judged by the independent observer of flatplay/judges/. Run by scripts/recognizability_study.sh:
#   flatplay agreement --config configs/compare/recognizability.yaml --doc docs/recognizability.md
# Runs go to OUT/<env>/<model id>/seed_K (played with --resume: a rerun plays only what is missing).
out: runs/recognizability
seeds: 0-9
fooled_prob: 0.9           # "the planner fooled the model": top prob >= 0.9 and the judge does not recognize its class
bootstrap: {n: 1000, level: 0.95, seed: 0}
envs:
  - name: shapegrid
    title: ShapeGridWorld (28 x 28, 20 pixels)
    plan: configs/plan/demo.yaml          # the demo's planner settings and RaIR schedule, 120 steps
    overrides: {}
    models:
      - id: regularized
        label: "builtin:digits (regularized)"   # compact-framed, lambda 0.4, R 6000 random + 3000 scrambled digits
        scorer: builtin:digits
      - id: unregularized
        label: "unregularized"                  # lambda 0, no random or scrambled data
        scorer: runs/recognizability/digits_unregularized.safetensors   # configs/train/digits_unregularized.yaml
  - name: tangram
    title: Tangram (7 pieces, the default env)
    plan: configs/plan/demo_tangram.yaml  # `flatplay demo --env tangram`: semantics only, 100 steps
    overrides: {}
    models:
      - id: finetuned
        label: "builtin:tangram (fine-tuned)"   # stage 2: entropy penalty (3.2) + uniform-labelled random arrangements
        scorer: builtin:tangram
      - id: base
        label: "builtin:tangram-base"           # stage 1: plain contrastive, no penalty, no random data
        scorer: builtin:tangram-base
  - name: tangram_rair
    title: Tangram, semantics + RaIR (lambda = 1, Section 3.5.2)
    plan: configs/plan/demo_tangram.yaml  # the same planner and steps as the row above, plus RaIR (2.29)
    overrides:
      reward.regularity.weight: 1.0       # lambda = 1 from the first step, as in Section 3.5.2
      reward.regularity.params: {precision: 28, granularity: 1, bidirectional: false, normalize: true, entities: vertices}
    models:
      - id: finetuned
        label: "builtin:tangram (fine-tuned) + RaIR"
        scorer: builtin:tangram
      - id: base
        label: "builtin:tangram-base + RaIR"
        scorer: builtin:tangram-base
