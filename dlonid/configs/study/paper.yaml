# The paper study at full scale: `make all` (or `make all STUDY=paper`). Its DLON is
# paper3_swivel (2026-12-15, issue #11: `dlonid calibrate --targets paper3_swivel`), in the
# paper's regime (rigid-body R² 0.990 / 0.523 on 60 trajectories; the paper's 0.972 / 0.477)
# and a stiff DLON by the 10 s rule; the study before it, on paper3, is `stiff`
# (`make all STUDY=stiff`). docs/notes/2026-12-15-regime.md.
name: paper
description: Toner et al. simulated study, full scale
seed: 0
dlon: paper3_swivel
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
  # the paper's protocol (the reference): one initial pose, one constant u per trajectory;
  # study paper_identifiable is this study with the default spread (docs/methods.md#identifiable-protocol)
  initial_pose_spread: [0.0, 0.0, 0.0]
  u_segment_s: 0.0
  u_low: [-0.05, -0.05, -0.15]         # admissible box U: vx, vy (m/s), wz (rad/s)
  u_high: [0.05, 0.05, 0.15]
  trim_s: [1.0, 4.0]
  end_margin_s: 0.5
  filter: {cutoff_hz: 5.0, order: 4}
  noise: {pos_std_m: 0.0, rot_std_rad: 0.0}
  splits: [0.70, 0.15, 0.15]
  jobs: 2                    # both cores; the dataset does not depend on it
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
maps:                        # fit-maps (Table I rows 1-3): full-batch L-BFGS, successive halving
  # issue #15: 0.4x the CPU of the AdamW study (20 trials per network, <= 150 epochs, median
  # pruner; bench/_maps_compare.py BASELINE) with Table I no worse: docs/notes/2026-12-15-maps-halving.md
  solver: lbfgs
  train_stride: 10           # every 10th sample of each training trajectory (3 Hz)
  lbfgs_iters: 20            # L-BFGS iterations per epoch
  lbfgs_history: 100         # curvature pairs; 20 left Ĥ 1.12x the AdamW study's error:
                             # docs/notes/2026-12-24-speed2.md
  n_trials: 3                # Optuna trials per network (ĥ and Ĥ)
  timeout_s: 1380            # wall-time guard for the whole stage (23 min); trials normally bind
  max_epochs: 200            # <= 4000 L-BFGS iterations per trial
  patience: 30               # early stopping on the validation loss
  lr_patience: 8             # (AdamW only)
  n_startup_trials: 4        # random trials before TPE
  pruner: halving            # rungs after 20, 60, 180 epochs; the best third goes on
  pruner_reduction: 3
  pruner_warmup_epochs: 20
  pruner_startup_trials: 1   # complete trials before it prunes
  search:
    n_layers: [3, 3]         # the AdamW study's best networks had 3 hidden layers, both maps
    width: [32, 128]
    activations: [silu]      # tanh never won a network in the AdamW study
    lr: [1.0e-3, 2.0e-2]             # (AdamW only)
    weight_decay: [1.0e-8, 1.0e-3]   # (AdamW only)
    batch_sizes: [256, 512, 1024]    # (AdamW only)
  jobs: 2                    # ĥ and Ĥ at once; the same trials as jobs 1
sindy:                       # fit-sindy (Table I row 4, rigid-body term, R^2)
  degree: 2                  # polynomial library on [y, u]
  optimizer: stlasso         # the paper's LS + lambda*L1 with minimum magnitude T (or stlsq)
  n_trials: 200              # Optuna trials over (lambda, T): ~0.1 s each
  lam_range: [1.0e-3, 1.0e+3]      # lambda, against the sum of squared residuals (log-uniform)
  threshold_range: [1.0e-3, 1.0]   # T, raw coefficient units (log-uniform)
  paper_trial: true          # evaluate the paper's lambda = 0.957, T = 0.108 first
  rollout_s: 11.0            # the figure's rollout; clipped to the 10.5 s trajectories
install:                     # run-install (Table III): Install-DLON with the TM-MPC, docs/methods.md#install-dlon
  # the paper's four problems designed for paper3_swivel (named easy, rotated, obstacles,
  # wall, as in the paper's Table III); the stiff study keeps the paper3 ones:
  # docs/notes/2026-12-24-problems-swivel.md
  problems: [paper3_swivel_easy, paper3_swivel_rotated, paper3_swivel_obstacles, paper3_swivel_wall]
  dlon_from: study           # installed with the study's DLON (the problems name it too)
  # residual and guarded are ours; sindy is fit-sindy's model as a closed-loop baseline (so
  # run-install follows fit-sindy)
  models: [rigid, composite, composite_residual, composite_guarded, sindy]
  control_rate_hz: 30        # F_c
  eps_g: 2.5e-5              # goal tolerance on d_beta, m^2 (5 mm)
  N_bar: 1800                # max control steps of one TM (60 s)
  max_tms: 12
  gamma: 0.99                # alpha_{k+1} = gamma alpha_k
  n_e_s: 1.0                 # N_e = F_c samples
  hold_max_force: 20.0       # gripper / mating force limit, N
  jobs: 2                    # runs in parallel; the runs do not depend on it
  mpc:
    N: 20                    # horizon, steps (0.67 s)
    Q: [0.25, 0.25, 0.0125]
    Q_delta: [1.0, 1.0, 0.05]
    p: 10.0
    beta: 0.05               # m^2
    u_low: [-0.05, -0.05, -0.3]    # the box U, as in collect
    u_high: [0.05, 0.05, 0.3]
    # rti_hpipm: the Gauss-Newton RTI step with HPIPM (rti: the same with sqpmethod + piqp)
    backend: rti_hpipm       # rti_hpipm | rti | fatrop | ipopt
    qpsol: piqp              # rti's QP solver
    # 0: a clearance row per circle; 2 (rows for the 2 circles nearest each path) is faster on
    # obstacles and wall, same plans up to QP tolerance (docs/notes/2026-12-15-mpc-speed.md)
    circle_slots: 0
    clearance_margin: 0.001  # m
