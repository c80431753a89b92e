# Section 3.3 "Trajectory Analysis with Closeness Costs" as a sweep: dense closeness to the house on
# Tangram (continuous, step 4, 128 trajectories, 3 inner iterations; configs/plan/tangram_closeness_house.yaml,
# whose reset puts the pieces at random places in the house's orientations), over the cost
# aggregation (2.40)-(2.45) x planning horizon x object persistency, 5 seeds each, 60 steps.
#   flatplay sweep --config configs/sweep/section33.yaml --workers 2 --out runs/sweep/section33
# (scripts/section33_study.sh runs it with the step-size sweep and writes docs/section33.md)
title: "Section 3.3: aggregation x horizon x persistency, dense closeness house"
base: configs/plan/tangram_closeness_house.yaml
overrides:
  run.max_steps: 60            # "success within 60 steps"
  run.animation_frames: 20     # keep the run directories small
axes:
  - name: aggregation          # sum-gamma with gamma 1 is sum and best-l/last-l with l 1 are best/last,
    values:                    # so those get gamma 0.9 and window 3
      - {label: sum, planner.cost_along_trajectory: sum}
      - {label: sum-gamma, planner.cost_along_trajectory: sum-gamma, planner.discount_factor: 0.9}
      - {label: best, planner.cost_along_trajectory: best}
      - {label: best-l, planner.cost_along_trajectory: best-l, planner.window: 3}
      - {label: last, planner.cost_along_trajectory: last}
      - {label: last-l, planner.cost_along_trajectory: last-l, planner.window: 3}
  - {key: planner.horizon, values: [4, 8, 16]}
  - {key: env.params.persistency, values: [1, 3]}
seeds: 0-4
metrics: [reached, first_reached_step, reward, steps]
best: [{metric: reached}, {metric: first_reached_step, mode: min}]
resources: {cpus: 1, gpus: 0}
