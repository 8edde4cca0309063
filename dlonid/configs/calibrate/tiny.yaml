# `dlonid calibrate --targets tiny`: a calibration of seconds (tests, probes, a quick look).
# 3 trajectories of 5 s, 2 stiff-DLO perturbations, a stiffness-only search, 2 trials. paper3
# on this protocol: R² 0.61 / -1.17 (its start-up transient dominates 5 s); stiffer candidates
# move more rigidly, towards the target 0.99 / 0.95.
name: tiny_cal
n_trials: 2
n_startup_trials: 2
seed: 1
targets: {r2_trans: 0.99, r2_rot: 0.95}
search:
  stiffness_scale: [1.5, 4.0]
  stiffness_ratio: null
  damping_scale: null
  drag_linear: null
  friction_scale: null
  joint_limit_deg: null
protocol: {n_trajectories: 3, duration_s: 5.0, trim_s: [1.0, 1.5]}
stdlo: {n_perturbations: 2}
