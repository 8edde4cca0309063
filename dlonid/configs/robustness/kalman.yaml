# Issue #12's target condition on the paper study (0.5 mm / 5 mrad pose noise, 1 control
# period of latency, 2 % dropout in bursts of 3 periods, 5 seeds, all four problems) for the
# rigid model and the paper's composite with every estimator: raw (the paper's), rigid_prior,
# integral_prior and kalman: 4 problems x (1 + 4) series x 5 seeds = 100 runs
# (docs/notes/2026-12-24-kalman.md). The noise curve of two series on obstacles and wall is
# the same sweep with --model, --estimator, --problem and --noise (see that note).
name: kalman
description: paper study, issue-12 target condition, rigid and composite x every estimator
study: paper
models: [rigid, composite]
estimators: [raw, rigid_prior, integral_prior, kalman]
noise:
  - {pos_std_m: 0.0005, rot_std_rad: 0.005}
latency_periods: [1]
dropout_rates: [0.02]
dropout_burst: 3.0
seeds: [0, 1, 2, 3, 4]
target_max_c_m: 0.002
