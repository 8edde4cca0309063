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
  u_low: [-0.05, -0.05, -0.3]
  u_high: [0.05, 0.05, 0.3]
  trim_s: [0.5, 1.5]
  end_margin_s: 0.5
  jobs: 1
