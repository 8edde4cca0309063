# A 4-terminal example (DLON tree4: a branch leaves the trunk part-way along it): the goals are
# the DLON at rest turned by 0.25 rad about its junction, each receptacle 65 mm ahead of its goal
# along the turn (radius 10 mm, r_t 25 mm: the cube's circumscribed radius is 24.7 mm, so a
# terminal at its goal is 10 mm outside its own receptacle's clearance ring). Terminal 2 has no
# receptacle: it is never selected. `tests/test_install.py` installs it.
name: tree4_turn
description: tree4 turned by 0.25 rad about its junction; terminal 2 is not installed
dlon: tree4
initial_pose: [0.0, 0.0, 0.0]
workspace: {x_min: -0.5, x_max: 0.9, y_min: -0.5, y_max: 0.6}
r_t: 0.025
r_eps: 0.02
receptacles:
- terminal: 3
  pose: [0.0089, -0.2066, -1.7039]
  r: 0.01
  offset: [-0.0093, -0.0643, 0.0]
- terminal: 1
  pose: [0.1991, 0.2576, 1.0872]
  r: 0.01
  offset: [-0.0238, -0.0605, 0.0]
- terminal: 0
  pose: [0.3497, 0.1564, 0.25]
  r: 0.01
  offset: [0.0, -0.065, 0.0]
obstacles: []
