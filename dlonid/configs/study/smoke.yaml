# A tiny study: the whole pipeline in a few minutes (`make smoke`); the tests use it.
name: smoke
description: tiny version of the paper study, for tests and a quick look
seed: 1
dlon: paper3
sim:
  rate_hz: 240
collect:
  n_trajectories: 12
  duration_s: 6.0
  sample_rate_hz: 30
  held_terminal: 0
  initial_pose_spread: [0.0, 0.0, 0.0]   # the paper's protocol, as the paper study
  u_segment_s: 0.0
  u_low: [-0.05, -0.05, -0.15]
  u_high: [0.05, 0.05, 0.15]
  trim_s: [0.5, 1.5]
  end_margin_s: 0.5
  jobs: 1
maps:                        # fit-maps: a tiny budget, seconds
  n_trials: 3                # Optuna trials per network
  max_epochs: 15
  patience: 5
  n_startup_trials: 2
  pruner_startup_trials: 2
  pruner_warmup_epochs: 3
composite:                   # eval-composite: 4 s trajectories hold 1 s of fit + 2.5 s
  horizon_s: 2.5
sindy:                       # fit-sindy: a tiny budget, seconds
  n_trials: 5
install:                     # run-install: one short obstacle-free problem
  problems: [tiny]
  models: [rigid, composite]
  N_bar: 600
  max_tms: 6
