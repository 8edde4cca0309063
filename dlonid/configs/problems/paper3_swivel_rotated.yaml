# Paper problem `rotated` for the paper study's DLON paper3_swivel (Fig. 'simulated
# experiments' b): obstacle-free like `easy`, but the goals are the DLON turned by -90 degrees.
# On paper3_swivel the first TM (t1 held) turns t1 on its swivel while the cable lags; the
# second (t2 held, t1 mated) swings t0 on a ~0.6 m arc round t1 towards its goal. The stiff
# study keeps `rotated` (on paper3).
# Design (bench/design_problem.py; docs/notes/2026-12-24-problems-swivel.md): the goals of
# `rotated` (the DLON with S-bent branches, lateral tip shifts [-0.15, 0.03, -0.1] m, at
# junction pose [0.35, 0.1, -1.5708]) except branch a's, bent the other way: t0's goal is its
# mirror image across branch a's axis (a straight branch), so it lies on t0's arc before the
# point where t0 lands (t0 overshoots its goal). t0's receptacle keeps its distance from the
# goal (57.5 mm) and is turned about the goal to the bearing where its clearance ring cuts 5 mm
# into t0's arc in the probe run (`rotated`'s rigid run, whose receptacle lay away from the
# arc) while the arc's end stays >= 15 mm outside it:
#   bench/design_problem.py --problem rotated --dlon paper3_swivel --mirror 0
#       --junction 0.35 0.1 -1.5708 --terminal 0 --depth 0.005 --out FILE
# So t0's clearance constraint binds during t2's TM for any model that predicts t0's swing.
# With the paper3 rule no free terminal's constraint bound on paper3_swivel (every model gave
# the same run); a 10 mm cut made both models give up TMs (the note).
name: rotated
description: obstacle-free; goals rotated
dlon: paper3_swivel
initial_pose: [-0.5, 0.0, 0.0]
workspace: {x_min: -0.95, x_max: 0.75, y_min: -0.6, y_max: 0.6}
r_t: 0.032
r_eps: 0.02
receptacles:
- terminal: 0
  pose: [0.2591, 0.3403, 1.5708]
  r: 0.02
  offset: [0.0338, 0.0465, 0.0]
- terminal: 1
  pose: [0.3579, -0.2534, -1.5708]
  r: 0.02
  offset: [-0.0531, 0.022, 0.0]
- terminal: 2
  pose: [0.552, -0.0291, 0.18]
  r: 0.02
  offset: [0.0045, 0.0573, 0.0]
obstacles: []
