# Calibrated DLON paper3_cal30: made by `dlonid calibrate` from paper3.
# command: dlonid calibrate --study paper --targets paper3_settle30 --workdir data/calibrate-paper3-30
# (with the first configs/calibrate/paper3_settle30.yaml, commit 933836e: 8 trajectories a
#  trial, paper3.yaml's ranges; the narrowed 24-trajectory search since found 0.962 / 0.724 on
#  60 trajectories, this DLON 0.954 / 0.650, so this one is kept)
# date: 2026-12-15 15:01 UTC; seed 0; best of 40 trials (trial 17, D = 0.366)
# protocol: 8 trajectories x 15 s (trim 1-4 s), held terminal 0, u in [-0.05, -0.05, -0.15] .. [0.05, 0.05, 0.15]
# rigid-body R² of ydot (as fit-sindy reports it), target -> reached on the protocol:
#   translational 0.972 ± 0.02 -> 0.9611 (within)
#   rotational    0.477 ± 0.08 -> 0.4559 (within)
#   joint excursion (median peak-to-peak, no target): 0.0077 rad
# base paper3 on the same protocol: R² 0.9675 / 0.6678, joint excursion 0.0038 rad
# stiff DLO: 3 perturbations of ±0.15 rad settle within 2 mm in 30 s: worst 0.750 mm
# (re-checked with the hold rule, 17fff9f: settle in 21-25 s and stay within 2 mm to 45 s;
#  with 10 s: 21.8 mm, not a StDLO by the 10 s definition)
# parameters: stiffness_scale 1.73, damping_scale 0.172, drag_linear 24.05, drag_angular 36.17, friction_scale 1.706, joint_limit_deg 20.97, stiffness_ratio.b 0.3789, stiffness_ratio.c 0.4737
name: paper3_cal30
description: 'paper3 calibrated by `dlonid calibrate`: 3-terminal proxy of the paper''s wire harness (about
  650 mm tip to tip)'
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.045, mass: 0.02}
drag: {linear: 24.05, angular: 36.17}
stabiliser: {spring_factor: 5.0, damping_factor: 8.0}
branches:
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.02595, damping: 0.000344, joint_limit_deg: 20.97,
  joint_friction: 0.0003412, rest_curvature: 0.0, name: a, parent: null, at: 0.0, heading_deg: 180.0,
  length: 0.3}
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.009832, damping: 0.000344, joint_limit_deg: 20.97,
  joint_friction: 0.0003412, rest_curvature: 0.0, name: b, parent: null, at: 0.0, heading_deg: 0.0, length: 0.28}
- {links: 10, radius: 0.005, linear_density: 0.08, bending_stiffness: 0.009178, damping: 0.000344, joint_limit_deg: 20.97,
  joint_friction: 0.0003412, rest_curvature: 1.0, name: c, parent: null, at: 0.0, heading_deg: 90.0, length: 0.2}
