# `dlonid calibrate --dlon paper3_cal --targets paper3_lead`: paper3_cal (the 10 s stiff DLON of
# `--targets paper3`) with soft leads to the free connectors (Branch.tip) and dragging
# connectors (terminal.drag), towards the paper's rigid-body R² (Toner et al. SIII-C: 0.972
# translational, 0.477 rotational), under the 10 s stiff-DLO constraint. Geometry and link
# counts stay paper3's; the lead is the last link(s) of branches b and c (not of branch a,
# whose terminal the protocol holds). docs/notes/2026-12-15-regime.md says why these levers.
name: paper3_lead
n_trials: 40
n_startup_trials: 12
seed: 0
evaluate_base: true
targets:
  r2_trans: 0.972
  r2_rot: 0.477
  tol_trans: 0.02            # the issue's acceptance band
  tol_rot: 0.08
search:                      # [low, high], log-uniform; null keeps the base value
  stiffness_scale: [1.0, 4.0]       # x every branch's EI (of paper3_cal: x2.66 of paper3)
  stiffness_ratio: null
  damping_scale: null
  drag_linear: [10.0, 40.0]         # the angular medium drag follows (base ratio)
  friction_scale: null
  joint_limit_deg: null
  tip_links: [1, 2]                 # the soft lead: the last 1-2 links of branches b, c
  tip_stiffness_scale: [0.002, 0.05]
  terminal_drag_linear: [0.01, 1.0]     # N s/m on each connector
  terminal_drag_angular: [0.01, 0.15]   # N m s/rad on each connector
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
