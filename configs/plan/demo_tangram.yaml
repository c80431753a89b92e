# `flatplay demo --env tangram`: Tangram free play with builtin:tangram (the CLIP-architecture reward
# model trained here, configs/train/tangram_builtin.yaml) and the semantics reward alone (2.5): no
# closeness term, no RaIR. The default Tangram (Table A.4 best values: continuous x/y, x_step 5,
# continuous rotation, no flip, one piece per step in turn) rendered at 224 px, which is exactly the
# render spec recorded in the model's metadata (the planner's fit check compares it).
# tau 0.01 (the semantics reward's CLIP default) is the model's trained logit scale 100, so the
# probabilities are the ones the held-out numbers describe. The text/image baselines of (2.22) are
# off here; the model was trained so that "A white canvas" (the default l_b) means an empty canvas,
# e.g. --reward.semantics.params '{alpha_l: 0.3, tau: 0.01, normalize: true}'.
# Planner sized for a quick demo: 100 steps play in about 16 s on this 2-core machine (idle; README "Speed").
env:
  name: tangram
  params: {}
reward:
  semantics:
    weight: 1.0
    scorer: builtin:tangram
    params:
      tau: 0.01
      normalize: true
planner:
  horizon: 8
  n_trajectories: 64
  n_inner_iterations: 3
  init_std: 0.6
  elites_size: 10
  cost_along_trajectory: sum
run:
  max_steps: 100
  seed: 0
  cache: true
