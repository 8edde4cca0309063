# The paper study's four problems under realistic sensing (issue #12): pose noise from 0 to
# 1 mm / 10 mrad with one control period of latency and 2 % marker dropout (bursts of 3
# periods), the paper's composite (raw) beside ours (rigid_prior, composite_guarded) and the
# rigid model, on 5 seeds. The full grid is 4 problems x 5 (model, estimator) x 4 levels x
# 5 seeds = 400 runs; `--problem` / `--noise` / `--seed` run a part of it into the same
# work directory (a run already made is kept).
name: paper
description: paper study, noise 0-1 mm / 0-10 mrad, 1 period latency, 2 % dropout
study: paper
models: [rigid, composite, composite_guarded]
estimators: [raw, rigid_prior]
noise:
  - {pos_std_m: 0.0, rot_std_rad: 0.0}
  - {pos_std_m: 0.00025, rot_std_rad: 0.0025}
  - {pos_std_m: 0.0005, rot_std_rad: 0.005}
  - {pos_std_m: 0.001, rot_std_rad: 0.01}
latency_periods: [1]
dropout_rates: [0.02]
dropout_burst: 3.0
seeds: [0, 1, 2, 3, 4]
target_max_c_m: 0.002
