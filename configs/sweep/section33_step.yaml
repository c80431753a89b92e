# Section 3.3, the env's step size: a continuous action a in [-1, 1] moves a piece a / step canvas
# widths (rotation unchanged), so step 2 allows half the canvas per action and step 8 an eighth.
# Dense closeness house as in section33.yaml, horizon 8, persistency 1, the two aggregations that work.
#   flatplay sweep --config configs/sweep/section33_step.yaml --workers 2 --out runs/sweep/section33_step
title: "Section 3.3: env step size x aggregation, dense closeness house"
base: configs/plan/tangram_closeness_house.yaml
overrides:
  run.max_steps: 60
  run.animation_frames: 20
axes:
  - name: step
    values:
      - {label: 2, env.params.x_step: 2, env.params.y_step: 2}
      - {label: 4, env.params.x_step: 4, env.params.y_step: 4}
      - {label: 8, env.params.x_step: 8, env.params.y_step: 8}
  - {key: planner.cost_along_trajectory, values: [sum, best]}
seeds: 0-4
metrics: [reached, first_reached_step, reward, steps]
best: [{metric: reached}, {metric: first_reached_step, mode: min}]
