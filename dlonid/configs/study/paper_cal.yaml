# The paper study on the calibrated DLON paper3_cal (`dlonid calibrate --targets paper3`,
# issue #11): the paper study as it was then, on this DLON (paper.yaml has since moved to
# paper3_swivel, L-BFGS maps with successive halving, the sindy model in run-install and the
# rti_hpipm MPC backend; this file keeps AdamW maps and the rti backend). `make all STUDY=paper_cal`.
name: paper_cal
description: Toner et al. simulated study, full scale, on the calibrated DLON paper3_cal
seed: 0
dlon: paper3_cal
sim:
  rate_hz: 240               # F_s
  hold_max_force: 200.0      # N
  hold_lead: 5.0
  max_joint_speed: 90.0      # rad/s, divergence threshold
collect:
  n_trajectories: 300
  duration_s: 15.0
  sample_rate_hz: 30         # F_c
  held_terminal: 0
  initial_pose: [0.0, 0.0, 0.0]       # junction pose at the start, m m rad
  initial_pose_spread: [0.0, 0.0, 0.0]   # the paper's protocol, as the paper study
  u_segment_s: 0.0
  u_low: [-0.05, -0.05, -0.15]         # admissible box U: vx, vy (m/s), wz (rad/s)
  u_high: [0.05, 0.05, 0.15]
  trim_s: [1.0, 4.0]
  end_margin_s: 0.5
  filter: {cutoff_hz: 5.0, order: 4}
  noise: {pos_std_m: 0.0, rot_std_rad: 0.0}
  splits: [0.70, 0.15, 0.15]
  jobs: 1
composite:                   # eval-composite (Table II)
  n_e_s: 1.0                 # N_e = F_c samples (one second)
  horizon_s: 5.0             # 5 F_c steps
  gamma_rule: validation     # gamma = argmin of the validation score over gamma_grid
  gamma: 0.95                # used only with gamma_rule: fixed (or --gamma)
  gamma_grid: [0.8, 0.85, 0.9, 0.93, 0.95, 0.96, 0.97, 0.98, 0.985, 0.99, 0.995, 0.998]
  alpha_schedule: fixed      # alpha = gamma^N_e over the window (the other one is reported too)
  terminal_reduce: max       # worst free terminal per step, then max over the horizon
  ls_rcond: 1.0e-3           # minimum-norm least squares (ls_lam: 0)
  ls_lam: 0.0
maps:                        # fit-maps (Table I rows 1-3): budget for ~20 min on one core
  n_trials: 20               # Optuna trials per network (ĥ and Ĥ)
  timeout_s: 1380            # wall-time guard for the whole stage (23 min); trials normally bind
  max_epochs: 150
  patience: 20               # early stopping on the validation loss
  lr_patience: 8             # halve the learning rate after 8 epochs without improvement
  n_startup_trials: 8        # random trials before TPE
  pruner_startup_trials: 4   # median pruner: complete trials before it prunes
  pruner_warmup_epochs: 10
  search:
    n_layers: [1, 4]
    width: [16, 128]
    activations: [tanh, silu]
    lr: [1.0e-3, 2.0e-2]
    weight_decay: [1.0e-8, 1.0e-3]
    batch_sizes: [256, 512, 1024]
  jobs: 1
sindy:                       # fit-sindy (Table I row 4, rigid-body term, R^2)
  degree: 2                  # polynomial library on [y, u]
  optimizer: stlasso         # the paper's LS + lambda*L1 with minimum magnitude T (or stlsq)
  n_trials: 200              # Optuna trials over (lambda, T): ~0.1 s each
  lam_range: [1.0e-3, 1.0e+3]      # lambda, against the sum of squared residuals (log-uniform)
  threshold_range: [1.0e-3, 1.0]   # T, raw coefficient units (log-uniform)
  paper_trial: true          # evaluate the paper's lambda = 0.957, T = 0.108 first
  rollout_s: 11.0            # the figure's rollout; clipped to the 10.5 s trajectories
install:                     # run-install (Table III): Install-DLON with the TM-MPC, docs/methods.md#install-dlon
  # the paper3 problems (this DLON is paper3's geometry with other material; the
  # paper3_swivel_* ones were designed by simulating paper3_swivel), installed with this
  # study's DLON paper3_cal, the one its models are fitted on (until 2026-12-24 they were
  # installed with the problems' paper3)
  problems: [easy, rotated, obstacles, wall]   # dlonid/configs/problems/NAME.yaml
  dlon_from: study
  models: [rigid, composite, composite_residual, composite_guarded]  # the last two are ours
  control_rate_hz: 30        # F_c
  eps_g: 2.5e-5              # goal tolerance on d_beta, m^2 (5 mm)
  N_bar: 1800                # max control steps of one TM (60 s)
  max_tms: 12
  gamma: 0.99                # alpha_{k+1} = gamma alpha_k
  n_e_s: 1.0                 # N_e = F_c samples
  hold_max_force: 20.0       # gripper / mating force limit, N
  mpc:
    N: 20                    # horizon, steps (0.67 s)
    Q: [0.25, 0.25, 0.0125]
    Q_delta: [1.0, 1.0, 0.05]
    p: 10.0
    beta: 0.05               # m^2
    u_low: [-0.05, -0.05, -0.3]    # the box U, as in collect
    u_high: [0.05, 0.05, 0.3]
    backend: rti             # rti (sqpmethod + piqp, one Gauss-Newton iteration) | fatrop | ipopt
    qpsol: piqp
    clearance_margin: 0.001  # m
