# Solvability of the dense closeness house from the harder reset (issue 13): pieces at random places
# in the assembled square's orientations (env.params.initial_figure: square), so that the roof and
# body triangles must turn by 45-90 degrees amid their neighbours. With the Section 3.3 settings
# (configs/plan/tangram_closeness_house.yaml, best, horizon 8, 128 trajectories) it reaches the house
# in 3 of 10 seeds within 60 steps. Here: 100 steps and the levers that act on turning amid
# neighbours: the rotation step (r_step 2 allows pi/2 per action, 4 allows pi/4), the persistency
# (3: a piece keeps the focus for 3 steps) and the planner budget (trajectories), 5 seeds each.
#   flatplay sweep --config configs/sweep/house_hard_reset.yaml --workers 2 --out runs/sweep/house_hard_reset
# then confirm the best settings on 10 seeds: the same command with --seeds 0-9 --resume (the ids are
# stable, so seeds 0-4 are kept and 5-9 added), restricted to them with --axes as in
# scripts/section33_study.sh.
title: "Harder reset (square orientations): dense closeness house within 100 steps"
base: configs/plan/tangram_closeness_house.yaml
overrides:
  env.params.initial_figure: square
  run.max_steps: 100
  run.animation_frames: 20
axes:
  - {key: env.params.r_step, values: [2, 4]}
  - {key: env.params.persistency, values: [1, 3]}
  - {key: planner.n_trajectories, values: [128, 256]}
seeds: 0-4
metrics: [reached, first_reached_step, reward, steps]
best: [{metric: reached}, {metric: first_reached_step, mode: min}]
