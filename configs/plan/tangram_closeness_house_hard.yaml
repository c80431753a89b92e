# The harder Section 3.3 reset: pieces start at random places in the default square's orientations,
# so the roof and the body triangle must turn by 45-90 degrees amid their neighbours.
# Found by `flatplay sweep --config configs/sweep/house_hard_reset.yaml` (docs/section33.md):
# best aggregation, horizon 8, persistency 1 and 256 trajectories (instead of 128) reach the house
# in 9 of 10 seeds within 100 steps (r_step 2: 65 steps on average; r_step 4: 9/10 too, 55 steps).
#   flatplay plan --config configs/plan/tangram_closeness_house_hard.yaml --seeds 0-9 --out runs/house_hard
env:
  name: tangram
  params:
    x_size: 1
    y_size: 1
    x_step: 4
    y_step: 4
    r_size: 1
    r_step: 2          # at most pi/2 per action
    rotate: true
    flip: false
    persistency: 1
    initial_figure: square
reward:
  closeness:
    weight: 1.0
    target: house
    kind: dense
    epsilon: 0.051     # Table C.3
    stop_when_reached: true
planner:
  horizon: 8
  n_trajectories: 256  # the budget the harder reset needs (128: 3-4 of 5 seeds)
  n_inner_iterations: 3
  init_std: 0.6
  elites_size: 20
  cost_along_trajectory: best
run:
  max_steps: 100
