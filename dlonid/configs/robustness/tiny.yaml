# A tiny sweep for a quick look: the smoke study's short problem, noiseless and at
# 0.5 mm / 5 mrad with one period of latency and 2 % dropout, two seeds (minutes).
name: tiny
description: smoke study, tiny problem, two sensing conditions, two seeds
study: smoke
problems: [tiny]
models: [rigid, composite]
estimators: [raw, rigid_prior]
noise:
  - {pos_std_m: 0.0, rot_std_rad: 0.0}
  - {pos_std_m: 0.0005, rot_std_rad: 0.005}
latency_periods: [1]
dropout_rates: [0.02]
seeds: [0, 1]
