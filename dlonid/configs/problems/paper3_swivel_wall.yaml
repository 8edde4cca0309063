# Paper problem `wall` for the paper study's DLON paper3_swivel (Fig. 'simulated experiments'
# d): the DLON starts behind a wall of obstacles and must be dragged around its end. The stiff
# study keeps `wall` (on paper3).
# Design: the geometry of `wall` unchanged (goals = the DLON with S-bent branches, lateral tip
# shifts [0.15, -0.03, -0.1] m, at junction pose [0.32, 0.18, 0.6]; the wall's height from
# `bench/scan_problem.py` on paper3, 2026-12-13-wall-scan.md). The trailing free terminals are
# pulled round the wall's top end during the first TM, so their clearance constraints bind
# for any model that predicts where they go (on paper3 the cable followed the held terminal
# closely enough that they never did). Verdict checked with `bench/scan_problem.py` (wall
# shifted by 5 mm either way in x and y): docs/notes/2026-12-24-problems-swivel.md.
name: wall
description: the DLON starts behind a wall of obstacles
dlon: paper3_swivel
initial_pose: [-0.75, -0.55, 0.6]
workspace: {x_min: -1.25, x_max: 1.0, y_min: -0.75, y_max: 0.75}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [0.2039, -0.1357, 3.7416]
  r: 0.02
  offset: [0.0, -0.0575, 0.0]
- terminal: 1
  pose: [0.5523, 0.3724, 0.6]
  r: 0.02
  offset: [0.0, -0.0575, 0.0]
- terminal: 2
  pose: [0.3094, 0.4229, 2.3508]
  r: 0.02
  offset: [0.0, 0.0575, 0.0]
obstacles:
- {x: 0.0, y: -0.10, r: 0.045}
- {x: 0.0, y: -0.20, r: 0.045}
- {x: 0.0, y: -0.30, r: 0.045}
- {x: 0.0, y: -0.40, r: 0.045}
- {x: 0.0, y: -0.50, r: 0.045}
- {x: 0.0, y: -0.60, r: 0.045}
