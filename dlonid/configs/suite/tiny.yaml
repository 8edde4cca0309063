# A tiny suite for the tests: two small cases (3 terminals, short moves, each with obstacles
# with probability 0.5; seed 7 draws none)
# installed with the smoke study's short limits; seconds per case.
name: tiny
description: two small random cases, for the tests
seed: 7
n_cases: 2
study: smoke
models: [rigid, composite]
max_attempts: 40
dlon:
  base: paper3
  terminals: [3, 3]
  length_m: [0.15, 0.3]
problem:
  move_m: [0.15, 0.25]
  turn_rad: [-0.2, 0.2]
  bend_rad: 0.4
  obstacle_fraction: 0.5
stdlo: {n_perturbations: 1, settle_s: 4.0, hold_s: 1.0}
