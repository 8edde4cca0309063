# `easy` with one obstacle beside terminal 2's start (the situation of the paper's physical
# experiment): SELECT picks terminal 2 first (it starts closest to violation, next to the
# obstacle), and its branch, caught on the obstacle's left side, cannot be dragged past it by
# the 20 N gripper: the held terminal stops within about 2.5 s while the MPC keeps commanding
# full speed. The paper's SELECT spends a whole N_bar TM on it; the stall_aware planner ends the
# TM at the stall and takes terminal 1 instead (docs/notes/2026-12-15-planner.md). Obstacle
# placement found by simulating a few positions beside terminal 2's start (same note).
name: paper3_blocked
description: easy with an obstacle beside terminal 2's start; its first TM stalls
dlon: paper3
initial_pose: [-0.45, 0.0, 0.0]
workspace: {x_min: -0.95, x_max: 0.75, y_min: -0.45, y_max: 0.5}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [-0.0563, -0.1921, 3.1416]
  r: 0.02
  offset: [0.0178, -0.0547, 0.0]
- terminal: 1
  pose: [0.5493, -0.0599, 0.0]
  r: 0.02
  offset: [-0.049, 0.03, 0.0]
- terminal: 2
  pose: [0.3291, 0.202, 1.7508]
  r: 0.02
  offset: [0.0045, 0.0573, 0.0]
obstacles:
- {x: -0.38, y: 0.14, r: 0.04}
