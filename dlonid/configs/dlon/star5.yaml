# A 5-terminal star: five straight branches of 0.20-0.25 m from one junction, 72 degrees
# apart, of tree4's stiffer material (it passes the stiff-DLO check: tests/test_stiffness.py).
# Used by the problem `star5_stretch` (a repeated failure of the paper's SELECT,
# docs/notes/2026-12-15-planner.md).
name: star5
description: 5-terminal star, straight branches 72 degrees apart
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.045, mass: 0.02}
drag: {linear: 4.0, angular: 4.0}
defaults:
  links: 8
  radius: 0.005
  linear_density: 0.08
  bending_stiffness: 0.1
  damping: 0.002
  joint_limit_deg: 30
  joint_friction: 0.0002
  rest_curvature: 0.0
branches:
  - {name: a, heading_deg: 0, length: 0.25}
  - {name: b, heading_deg: 72, length: 0.20}
  - {name: c, heading_deg: 144, length: 0.22}
  - {name: d, heading_deg: 216, length: 0.20}
  - {name: e, heading_deg: 288, length: 0.24}
