# Planner preset "default": every PlannerConfig setting at its built-in default (the reference's values,
# REFERENCE.md; each explained in rope_planning/planning/config_parts.py and docs/planning.md).
# `rope-planning plan|demo|benchmark --preset default` runs with exactly PlannerConfig().
search:
  planner: RRT
  max_consecutive_rejections: 32
  goal_bias: 0.05
  candidates_per_extension: 1
  batch_size: 64
  batch_tree_fraction: 0.25
  min_control_steps: 1
  max_control_steps: 1
  rope_bounds_margin: null
  rope_weight: 0.3
  clearance_resolution: 0.01
  tree_edges_kept: 3000
gate:
  accept_threshold: 0.5
  ensemble_threshold: null
recovery:
  samples: 32
  noise: 0.02
trial:
  attempt_time_s: 60.0
  execution_reserve_s: 2.0
  budget_kind: robot
  attempt_extensions: 60000
  trial_extensions: 180000
  max_replans: 500
  max_stuck_replans: 20
mppi:
  samples: 256
  horizon: 12
  temperature: 0.05
  iterations: 3
  collision_penalty: 10.0
