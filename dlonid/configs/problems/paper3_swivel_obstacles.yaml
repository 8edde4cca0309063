# Paper problem `obstacles` for the paper study's DLON paper3_swivel (Fig. 'simulated
# experiments' c): two rows of obstacles form a narrowing the DLON must pass; the terminals'
# clearance leaves about 5 cm on each side. The stiff study keeps `obstacles` (on paper3).
# Design: the geometry of `obstacles` unchanged (goals = the DLON with S-bent branches,
# lateral tip shifts [0.15, -0.03, -0.1] m, at junction pose [0.55, 0.0, 0.0]; each receptacle
# beside its goal on the side away from where its terminal lands). The narrowing lies across
# the first TM's path: the trailing free terminals pass between the rows while the held one is
# dragged through, so their clearance constraints bind for any model that predicts where they
# go. Verdict checked with `bench/scan_problem.py` (obstacles shifted by 5 mm either way in x
# and y): docs/notes/2026-12-24-problems-swivel.md.
name: obstacles
description: a narrowing (two rows of obstacles) the DLON must pass
dlon: paper3_swivel
initial_pose: [-0.6, 0.0, 0.0]
workspace: {x_min: -1.05, x_max: 1.0, y_min: -0.45, y_max: 0.55}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [0.2937, -0.1921, 3.1416]
  r: 0.02
  offset: [0.0178, -0.0547, 0.0]
- terminal: 1
  pose: [0.8993, -0.0599, 0.0]
  r: 0.02
  offset: [-0.049, 0.03, 0.0]
- terminal: 2
  pose: [0.6791, 0.202, 1.7508]
  r: 0.02
  offset: [0.0045, 0.0573, 0.0]
obstacles:
- {x: -0.12, y: 0.37, r: 0.04}
- {x: 0.0, y: 0.36, r: 0.04}
- {x: 0.12, y: 0.37, r: 0.04}
- {x: -0.12, y: -0.15, r: 0.04}
- {x: 0.0, y: -0.14, r: 0.04}
- {x: 0.12, y: -0.15, r: 0.04}
