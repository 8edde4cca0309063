# Paper problem `rotated` (Fig. 'simulated experiments' b): obstacle-free like `easy`, but the goals
# are the DLON turned by -90 degrees: the first TM carries and rotates it (the DLON lags in rotation).
# Design: the goals are the DLON with S-bent branches (lateral tip shifts [-0.15, 0.03, -0.1] m,
# no end rotation) at junction pose [0.35, 0.1, -1.5708], so after the first TM the other
# terminals land away from their goals; each receptacle sits beside its goal, on the side away
# from where its terminal lands and travels (found by simulating the installation). offset is
# the goal in the receptacle's frame: the cube sits 15 mm clear of the cylinder.
name: rotated
description: obstacle-free; goals rotated
dlon: paper3
initial_pose: [-0.5, 0.0, 0.0]
workspace: {x_min: -0.95, x_max: 0.75, y_min: -0.6, y_max: 0.6}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [0.5421, 0.3563, 1.5708]
  r: 0.02
  offset: [0.0178, 0.0547, 0.0]
- terminal: 1
  pose: [0.3579, -0.2534, -1.5708]
  r: 0.02
  offset: [-0.0531, 0.022, 0.0]
- terminal: 2
  pose: [0.552, -0.0291, 0.18]
  r: 0.02
  offset: [0.0045, 0.0573, 0.0]
obstacles: []
