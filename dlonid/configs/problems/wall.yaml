# Paper problem `wall` (Fig. 'simulated experiments' d): the DLON starts behind a wall of obstacles
# and must be dragged around its end; the trailing terminal passes its end just outside the
# clearance ring.
# The wall's height was chosen with `bench/scan_problem.py --problem wall --shift 0 DY`
# (measured here): as shipped (top cylinder at y = -0.10) both models install in
# 3 TMs with max c(y) -6.3 mm; 10 mm higher, both violate by 1.5 mm after a release (the cable
# relaxes once let go, which neither model predicts); 20 mm higher (the first design), the
# composite model gives up one TM and both violate by 6-7 mm.
# Design: the goals are the DLON with S-bent branches (lateral tip shifts [0.15, -0.03, -0.1] m,
# no end rotation) at junction pose [0.32, 0.18, 0.6], so after the first TM the other
# terminals land away from their goals; each receptacle sits beside its goal, on the side away
# from where its terminal lands and travels (found by simulating the installation). offset is
# the goal in the receptacle's frame: the cube sits 15 mm clear of the cylinder.
name: wall
description: the DLON starts behind a wall of obstacles
dlon: paper3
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
