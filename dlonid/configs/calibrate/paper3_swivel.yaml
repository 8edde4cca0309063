# `dlonid calibrate --dlon paper3_cal --targets paper3_swivel`: paper3_cal (the 10 s stiff DLON
# of `--targets paper3`), stiffer, with swivelling connectors (Branch.swivel: a sprung joint at
# the cube's centre) that drag (terminal.drag) on branches b and c (not on branch a, whose
# terminal the protocol holds), towards the paper's rigid-body R² (Toner et al. SIII-C: 0.972
# translational, 0.477 rotational) under the 10 s stiff-DLO constraint. The connector's heading
# relaxes with a time constant of about terminal.drag.angular / swivel.stiffness (seconds)
# without moving its centre; the ranges are narrowed around the manual scan of
# docs/notes/2026-12-15-regime.md. Geometry and link counts stay paper3's.
name: paper3_swivel
n_trials: 20
n_startup_trials: 8
seed: 0
evaluate_base: true
targets:
  r2_trans: 0.972
  r2_rot: 0.477
  tol_trans: 0.02            # the issue's acceptance band
  tol_rot: 0.08
search:                      # [low, high], log-uniform; null keeps the base value
  stiffness_scale: [1.2, 1.8]       # x every branch's EI (of paper3_cal: x2.66 of paper3)
  stiffness_ratio: null
  damping_scale: null
  drag_linear: [25.0, 40.0]         # the angular medium drag follows (base ratio)
  friction_scale: null
  joint_limit_deg: null
  swivel_stiffness: [0.001, 0.004]      # N m/rad, the connectors of branches b, c
  terminal_drag_angular: [0.003, 0.012] # N m s/rad on each connector
  terminal_drag_linear: [0.02, 0.5]     # N s/m on each connector
protocol:                    # per trial: the study's collection, fewer trajectories
  n_trajectories: 24         # 8 were not representative (docs/notes/2026-12-15-calibration.md)
  jobs: 1
stdlo:                       # the paper's StDLO definition (issue #11)
  n_perturbations: 3
  amplitude_rad: 0.15
  settle_s: 10.0
  tol_m: 0.002
  hold_s: 5.0
  seed: 0
