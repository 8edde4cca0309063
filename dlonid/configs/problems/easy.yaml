# Paper problem `easy` (Fig. 'simulated experiments' a): obstacle-free, the only obstacles are
# the receptacles. The DLON is carried right by about 0.65 m, then two short TMs bend it into place.
# Design: the goals are the DLON with S-bent branches (lateral tip shifts [0.15, -0.03, -0.1] m,
# no end rotation) at junction pose [0.2, 0.0, 0.0], so after the first TM the other
# terminals land away from their goals; each receptacle sits beside its goal, on the side away
# from where its terminal lands and travels (found by simulating the installation). offset is
# the goal in the receptacle's frame: the cube sits 15 mm clear of the cylinder.
name: easy
description: obstacle-free; only receptacles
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
obstacles: []
