# A 5-terminal harness of our own (DLON star5) where the paper's SELECT repeats one failure:
# the goals are star5's rest shape moved 0.35 m along x, each receptacle 65 mm ahead of its goal along the terminal's heading
# (radius 10 mm). Dragged right, the star is caught (the held terminal stops within 3 s with
# nothing mated; the receptacles are physical cylinders in the arms' path) and the 20 N gripper
# stalls; the paper's SELECT then picks terminal 1 and repeats the same stalled 60 s TM until
# max_tms (docs/notes/2026-12-15-planner.md). Until 2026-12-24 terminal 0's goal was 0.06 m
# further out along its branch: 0.548 m from terminal 2's with 0.515 m of cable between them,
# which the problem checks' reach rule now refuses (docs/notes/2026-12-24-random50.md), so it
# is the rest shape's like the others (runs in older notes are of the old file).
name: star5_stretch
description: star5 moved 0.35 m; the dragged star is caught and stalls
dlon: star5
initial_pose: [0.0, 0.0, 0.0]
workspace: {x_min: -0.45, x_max: 0.85, y_min: -0.5, y_max: 0.5}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [0.6875, 0.0, 0.0]
  r: 0.01
  offset: [-0.065, 0.0, 0.0]
- terminal: 1
  pose: [0.4388, 0.2734, 1.2566]
  r: 0.01
  offset: [-0.065, 0.0, 0.0]
- terminal: 2
  pose: [0.1012, 0.1807, 2.5133]
  r: 0.01
  offset: [-0.065, 0.0, 0.0]
- terminal: 3
  pose: [0.1174, -0.169, 3.7699]
  r: 0.01
  offset: [-0.065, 0.0, 0.0]
- terminal: 4
  pose: [0.4512, -0.3115, 5.0265]
  r: 0.01
  offset: [-0.065, 0.0, 0.0]
obstacles: []
