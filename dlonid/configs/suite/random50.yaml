# The generalisation suite of issue #13: 50 random DLONs (3-6 terminals, side branches part-way
# along others, paper3's material scaled) with a random problem each (goals: the rest shape
# moved, turned and bent; receptacles beside the goals; a third with a narrowing or a wall).
# `dlonid generate --suite random50` draws the cases into data/benchmark/random50/cases/;
# `dlonid benchmark --suite random50` installs every case with each model.
name: random50
description: 50 random harnesses and problems (3-6 terminals, a third with obstacles)
seed: 2026
n_cases: 50
study: paper                 # physics, install / planner / MPC settings and seed of the runs
models: [rigid, composite, composite_guarded]
dlon:
  base: paper3
  terminals: [3, 6]
  length_m: [0.12, 0.45]
problem:
  obstacle_fraction: 0.34
