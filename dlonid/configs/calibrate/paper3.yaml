# `dlonid calibrate --targets paper3`: paper3 towards the paper's rigid-body R² (Toner et al.
# SIII-C: 0.972 translational, 0.477 rotational), under the stiff-DLO constraint.
name: paper3_cal
n_trials: 40
n_startup_trials: 10
seed: 0
evaluate_base: true
targets:
  r2_trans: 0.972
  r2_rot: 0.477
  tol_trans: 0.02            # the issue's acceptance band
  tol_rot: 0.08
search:                      # [low, high], log-uniform; null keeps the base value
  stiffness_scale: [0.02, 3.0]      # x every branch's EI
  stiffness_ratio: [0.2, 5.0]       # x EI of branches b and c (branch a: the held one)
  damping_scale: [0.05, 5.0]        # x joint damping
  drag_linear: [0.1, 40.0]
  drag_angular: [0.1, 60.0]         # explicit angular damping is unstable above ~240 at 240 Hz
  friction_scale: [0.1, 10.0]       # x joint friction
  joint_limit_deg: [8.0, 60.0]
protocol:                    # per trial: the study's collection, fewer trajectories
  n_trajectories: 8
  jobs: 1
stdlo:                       # the paper's StDLO definition (issue #11)
  n_perturbations: 3
  amplitude_rad: 0.15
  settle_s: 10.0
  tol_m: 0.002
  hold_s: 5.0                # and stay within it until 15 s (an oscillation passing by fails)
  seed: 0
