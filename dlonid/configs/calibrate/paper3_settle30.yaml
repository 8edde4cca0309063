# `dlonid calibrate --targets paper3_settle30`: paper3 towards the paper's rigid-body R² (Toner
# et al. SIII-C: 0.972 translational, 0.477 rotational) under a relaxed stiff-DLO constraint:
# 2 mm within 30 s (and for 15 s more) instead of 10 s, which leaves room for slow relaxation.
# Ranges: the region where a first, wider search (8 trajectories a trial) found its best; 24
# trajectories a trial, because 8 scored rotational R² 0.1-0.2 below a 60-trajectory collection.
name: paper3_cal30
n_trials: 30
n_startup_trials: 8
seed: 0
evaluate_base: true
targets:
  r2_trans: 0.972
  r2_rot: 0.477
  tol_trans: 0.02
  tol_rot: 0.08
search:
  stiffness_scale: [0.5, 4.0]
  stiffness_ratio: [0.2, 2.0]
  damping_scale: [0.05, 1.0]
  drag_linear: [5.0, 40.0]
  drag_angular: [1.0, 60.0]
  friction_scale: [0.3, 5.0]
  joint_limit_deg: [10.0, 40.0]
protocol:
  n_trajectories: 24
  jobs: 1
stdlo:
  n_perturbations: 3
  amplitude_rad: 0.15
  settle_s: 30.0             # paper3 itself settles in 16-19 s (tests/test_stiffness.py)
  tol_m: 0.002
  seed: 0
