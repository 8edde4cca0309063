# A 4-terminal harness of another shape and stiffness: a trunk from the junction with a branch
# leaving part-way along it, plus two branches from the junction. Softer and lighter than paper3.
name: tree4
description: 4-terminal tree, one branch starting part-way along the trunk
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.035, mass: 0.015}
drag: {linear: 4.0, angular: 4.0}
defaults:
  links: 8
  radius: 0.004
  linear_density: 0.06
  bending_stiffness: 0.1
  damping: 0.0015
  joint_limit_deg: 30
  joint_friction: 0.0001
  rest_curvature: 0.0
branches:
  - {name: trunk, heading_deg: 0, length: 0.36, links: 12, bending_stiffness: 0.15}
  - {name: side, parent: trunk, at: 0.5, heading_deg: 60, length: 0.16, rest_curvature: -1.5}
  - {name: left, heading_deg: 150, length: 0.22}
  - {name: right, heading_deg: -130, length: 0.18, rest_curvature: 2.0}
