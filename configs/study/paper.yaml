# The paper study at full scale: `make all` (or `make all STUDY=paper`).
name: paper
description: Toner et al. simulated study, full scale
seed: 0
dlon: paper3
sim:
  rate_hz: 240               # F_s
  hold_max_force: 200.0      # N
  hold_lead: 5.0
  max_joint_speed: 90.0      # rad/s, divergence threshold
collect:
  n_trajectories: 300
  duration_s: 15.0
  sample_rate_hz: 30         # F_c
  held_terminal: 0
  initial_pose: [0.0, 0.0, 0.0]       # junction pose at the start, m m rad
  u_low: [-0.05, -0.05, -0.3]          # admissible box U: vx, vy (m/s), wz (rad/s)
  u_high: [0.05, 0.05, 0.3]
  trim_s: [1.0, 4.0]
  end_margin_s: 0.5
  filter: {cutoff_hz: 5.0, order: 4}
  noise: {pos_std_m: 0.0, rot_std_rad: 0.0}
  splits: [0.70, 0.15, 0.15]
  jobs: 1
