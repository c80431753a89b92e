# `flatplay demo`: the README's first command. Free play on ShapeGridWorld (the default config the
# shipped model was trained for) with builtin:digits, sized for at most 3 minutes on two CPU cores:
# a shorter horizon and fewer trajectories than Table B.1 (16 / 128), and the score cache on.
# 120 steps (each of the 20 pixels moved 6 times) plan in about 10 CPU-seconds (seed 0; the whole
# command 16-19 CPU-s; issue 15): the flatnet reads its 28 x 28 input from the states, no image is
# drawn (FlatnetScorer.state_logits, ShapeGridCore.block_sums), and RaIR runs beside the model
# (TotalReward overlap); the run is bit-identical to the render path. 40 steps were too few to
# gather 20 scattered pixels into a stroke. Measured on seeds 0-2 (builtin lambda 0.4,
# R 3000): RaIR weight 1.0 let one seed collapse into RaIR-only lines at p 0.11; with a constant
# 0.5 seed 4 did the same (its random start is so flat that RaIR's larger differences swamped the
# semantic ones). iCEM ranks costs, so semantics alone, however flat, still orders the samples:
# RaIR is off for the first 30 steps and ramps to 1.0 by step 60 (Section 3.5.2: semantics first,
# then regularity; lambda = 1 is the thesis's weight). Until 21 December the ramp ended at 0.5; over
# 40 seeds (0-39) the ramp to 1.0 made the judge recognize the model's digit in 18 runs against 9
# (paired exact test p = 0.012; on the 30 seeds 10-39, never screened, 12 against 6), at the same cost
# (docs/recognizability.md, "The ShapeGridWorld demo").
env:
  name: shapegrid
  params: {}
reward:
  semantics:
    weight: 1.0
    scorer: builtin:digits
    params:
      tau: 1.0
      normalize: true
  regularity:
    weight: 1.0        # RaIR keeps the digit neat (Section 3.5.2), from step 30 on
    schedule: {kind: linear, start: 0.0, end: 1.0, ramp_start: 30, ramp_end: 60}
    params:
      precision: 1
      normalize: true
planner:
  horizon: 8
  n_trajectories: 64
  n_inner_iterations: 3
  init_std: 0.6
  elites_size: 10
  cost_along_trajectory: sum
run:
  max_steps: 120
  seed: 0
  cache: true
