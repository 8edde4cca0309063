# Calibrated DLON paper3_cal: made by `dlonid calibrate` from paper3.
# command: dlonid calibrate --study paper --targets paper3 --workdir data/calibrate-paper3-v2 --out configs/dlon/paper3_cal.yaml --trials 80
# date: 2026-12-15 15:11 UTC; seed 0; best of 80 trials (trial 67, D = 26.5)
# protocol: 8 trajectories x 15 s (trim 1-4 s), held terminal 0, u in [-0.05, -0.05, -0.15] .. [0.05, 0.05, 0.15]
# rigid-body R² of ydot (as fit-sindy reports it), target -> reached on the protocol:
#   translational 0.972 ± 0.02 -> 0.9880 (within)
#   rotational    0.477 ± 0.08 -> 0.8842 (outside)
#   joint excursion (median peak-to-peak, no target): 0.0027 rad
# base paper3 on the same protocol: R² 0.9675 / 0.6678, joint excursion 0.0038 rad
# stiff DLO: 3 perturbations of ±0.15 rad settle within 2 mm in 10 s and stay: worst 1.950 mm
# parameters: stiffness_scale 2.662, damping_scale 0.3765, drag_linear 28.89, drag_angular 0.5754, friction_scale 0.1357, joint_limit_deg 40.67, stiffness_ratio.b 0.5439, stiffness_ratio.c 0.4598
name: paper3_cal
description: 'paper3 calibrated by `dlonid calibrate`: 3-terminal proxy of the paper''s wire harness (about
  650 mm tip to tip)'
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.045, mass: 0.02}
drag: {linear: 28.89, angular: 0.5754}
stabiliser: {spring_factor: 5.0, damping_factor: 8.0}
branches:
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.03993, damping: 0.000753, joint_limit_deg: 40.67,
  joint_friction: 2.714e-05, rest_curvature: 0.0, name: a, parent: null, at: 0.0, heading_deg: 180.0,
  length: 0.3}
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.02172, damping: 0.000753, joint_limit_deg: 40.67,
  joint_friction: 2.714e-05, rest_curvature: 0.0, name: b, parent: null, at: 0.0, heading_deg: 0.0, length: 0.28}
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.01371, damping: 0.000753, joint_limit_deg: 40.67,
  joint_friction: 2.714e-05, rest_curvature: 1.0, name: c, parent: null, at: 0.0, heading_deg: 90.0, length: 0.2}
