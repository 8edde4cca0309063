# Calibrated DLON paper3_swivel: made by `dlonid calibrate` from paper3_cal.
# command: dlonid calibrate --study paper --dlon paper3_cal --targets paper3_swivel --workdir data/cal-swivel --jobs 1 -v
# date: 2026-12-15 23:00 UTC; seed 0; best of 20 trials (trial 15, D = 0.867)
# protocol: 24 trajectories x 15 s (trim 1-4 s), held terminal 0, u in [-0.05, -0.05, -0.15] .. [0.05, 0.05, 0.15]
# rigid-body R² of ydot (as fit-sindy reports it), target -> reached on the protocol:
#   translational 0.972 ± 0.02 -> 0.9906 (within)
#   rotational    0.477 ± 0.08 -> 0.4729 (within)
#   joint excursion (median peak-to-peak, no target): 0.0027 rad
# base paper3_cal on the same protocol: R² 0.9834 / 0.8823, joint excursion 0.0029 rad
# stiff DLO: 3 perturbations of ±0.15 rad settle within 2 mm in 10 s and stay: worst 0.909 mm; heading 0.0651 rad (not bounded)
# parameters: stiffness_scale 1.652, drag_linear 26.32, terminal_drag_linear 0.4084, terminal_drag_angular 0.009864, swivel_stiffness 0.0027
name: paper3_swivel
description: 'paper3_cal calibrated by `dlonid calibrate`: paper3 calibrated by `dlonid calibrate`: 3-terminal
  proxy of the paper''s wire harness (about 650 mm tip to tip)'
junction: {radius: 0.012, mass: 0.02}
terminal:
  size: 0.045
  mass: 0.02
  drag: {linear: 0.4084, angular: 0.009864}
drag: {linear: 26.32, angular: 0.5242}
stabiliser: {spring_factor: 5.0, damping_factor: 8.0}
branches:
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.06596, damping: 0.000753, joint_limit_deg: 40.67,
  joint_friction: 2.714e-05, rest_curvature: 0.0, name: a, parent: null, at: 0.0, heading_deg: 180.0,
  length: 0.3}
- links: 10
  radius: 0.005
  linear_density: 0.08
  bending_stiffness: 0.03588
  damping: 0.000753
  joint_limit_deg: 40.67
  joint_friction: 2.714e-05
  rest_curvature: 0.0
  swivel: {stiffness: 0.0027, damping: 0.0, limit_deg: 90.0}
  name: b
  parent: null
  at: 0.0
  heading_deg: 0.0
  length: 0.28
- links: 10
  radius: 0.005
  linear_density: 0.08
  bending_stiffness: 0.02265
  damping: 0.000753
  joint_limit_deg: 40.67
  joint_friction: 2.714e-05
  rest_curvature: 1.0
  swivel: {stiffness: 0.0027, damping: 0.0, limit_deg: 90.0}
  name: c
  parent: null
  at: 0.0
  heading_deg: 90.0
  length: 0.2
