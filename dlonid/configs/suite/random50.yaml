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
  # stiffer than paper3 (EI x 1.2-2.5, drag x 0.5-1): at paper3's own EI most 5-6 terminal
  # trees stay 3-130 mm off their rest shape after 10 s under the same joint friction, so
  # they fail the stiff-DLO check (docs/notes/2026-12-15-random50.md)
  bending_stiffness_scale: [1.2, 2.5]
  drag_scale: [0.5, 1.0]
# problem draws need no simulation (about 5 ms each); the receptacle rules of 2026-12-24
# (receptacle_side: travel) reject most draws of 5-6 terminal cases, some need over 400
max_problem_attempts: 4000
problem:
  obstacle_fraction: 0.34
  # the first-mate rule only: with the whole-order rule (the default, mating_order: whole) the
  # 6-terminal case c012 had no accepted draw in 60000 (407 CPU-s), so random50 cannot be
  # generated with it at these ranges; 30 of these 50 cases have no whole mating order (no
  # controller can install them keeping the free terminals graspable):
  # `python bench/mating_orders.py <workdir>/cases`, docs/notes/2026-12-24-deadlock.md
  mating_order: first
# the paper's StDLO definition (settle within 2 mm in 10 s), one perturbation per DLON (each
# check simulates 14 s; the default three make generation three times longer)
stdlo: {n_perturbations: 1, settle_s: 10.0, hold_s: 2.0}
