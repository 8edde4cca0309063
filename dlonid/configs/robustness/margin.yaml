# Issue #12's target condition on the paper study (0.5 mm / 5 mrad pose noise, 1 control
# period of latency, 2 % dropout in bursts of 3 periods, 5 seeds, all four problems) for the
# rigid model and the paper's composite with every estimator, as kalman.yaml, with the TM-MPC's
# `coast` clearance back-off (mpc.backoff; docs/methods.md#the-clearance-back-off): 100 runs.
# kalman.yaml is the same grid with the paper's TM-MPC (no back-off): the two sweeps' tables
# are the before and after of docs/notes/2026-12-24-margin.md.
name: margin
description: paper study, issue-12 target condition, rigid and composite x every estimator, coast back-off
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
install:
  mpc.backoff: coast
