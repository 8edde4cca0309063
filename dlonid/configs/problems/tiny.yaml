# Smoke problem: a short version of `easy` (the DLON starts next to its goals).
# Design: the goals are the DLON with S-bent branches (lateral tip shifts [0.15, -0.03, -0.1] m,
# no end rotation) at junction pose [0.15, -0.05, 0.0], so after the first TM the other
# terminals land away from their goals; each receptacle sits beside its goal, on the side away
# from where its terminal lands and travels (found by simulating the installation). offset is
# the goal in the receptacle's frame: the cube sits 15 mm clear of the cylinder.
name: tiny
description: 'smoke study: a short, obstacle-free installation'
dlon: paper3
initial_pose: [0.0, 0.0, 0.0]
workspace: {x_min: -0.6, x_max: 0.7, y_min: -0.4, y_max: 0.5}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [-0.1063, -0.2421, 3.1416]
  r: 0.02
  offset: [0.0178, -0.0547, 0.0]
- terminal: 1
  pose: [0.4968, -0.1137, 0.0]
  r: 0.02
  offset: [-0.0465, 0.0338, 0.0]
- terminal: 2
  pose: [0.2794, 0.1475, 1.7508]
  r: 0.02
  offset: [0.009, 0.0568, 0.0]
obstacles: []
