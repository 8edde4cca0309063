# The paper's simulated proxy harness (Toner et al. SIII-A): three stiff branches from one
# junction, ~650 mm in its longest direction, each ending in a 45 mm cube terminal.
# Terminal i ends branch i; terminal 0 is the one `collect` holds.
name: paper3
description: 3-terminal proxy of the paper's wire harness (about 650 mm tip to tip)
junction: {radius: 0.012, mass: 0.02}
terminal: {size: 0.045, mass: 0.02}
drag: {linear: 15.0, angular: 15.0} # medium drag (PyBullet linear/angularDamping)
stabiliser: {spring_factor: 5.0, damping_factor: 8.0}
defaults:                    # material shared by every branch unless it says otherwise
  links: 10
  radius: 0.005              # m
  linear_density: 0.08       # kg/m
  bending_stiffness: 0.015   # N m^2 (EI); joint spring k = EI / link length
  damping: 0.002             # N m s/rad
  joint_limit_deg: 25
  joint_friction: 0.0002     # N m
  rest_curvature: 0.0        # 1/m
branches:
  - {name: a, heading_deg: 180, length: 0.30}
  - {name: b, heading_deg: 0, length: 0.28}
  - {name: c, heading_deg: 90, length: 0.20, rest_curvature: 1.0, bending_stiffness: 0.0112}
