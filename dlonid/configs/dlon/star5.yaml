# A 5-terminal star of paper3's material: five straight branches of 0.20-0.25 m from one
# junction, 72 degrees apart. Used by the problem `star5_stretch` (the planner's repeated
# failure, docs/notes/2026-12-15-planner.md).
name: star5
description: 5-terminal star, paper3's material, straight branches 72 degrees apart
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.045, mass: 0.02}
drag: {linear: 15.0, angular: 15.0}
stabiliser: {spring_factor: 5.0, damping_factor: 8.0}
defaults:
  links: 8
  radius: 0.005
  linear_density: 0.08
  bending_stiffness: 0.015
  damping: 0.002
  joint_limit_deg: 25
  joint_friction: 0.0002
  rest_curvature: 0.0
branches:
  - {name: a, heading_deg: 0, length: 0.25}
  - {name: b, heading_deg: 72, length: 0.20}
  - {name: c, heading_deg: 144, length: 0.22}
  - {name: d, heading_deg: 216, length: 0.20}
  - {name: e, heading_deg: 288, length: 0.24}
