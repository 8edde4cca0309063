# Paper problem `easy` for the paper study's DLON paper3_swivel (Fig. 'simulated experiments' a):
# obstacle-free, the only obstacles are the receptacles. The first TM (t1 held) carries the
# DLON right by about 0.65 m, then two short TMs bend it into place. The stiff study keeps
# `easy` (on paper3).
# Design (bench/design_problem.py; docs/notes/2026-12-24-problems-swivel.md): the goals of
# `easy` (the DLON with S-bent branches, lateral tip shifts [0.15, -0.03, -0.1] m, at junction
# pose [0.2, 0.0, 0.0]) except branch c's, bent the other way (+0.1 m): t2's goal then lies on
# the path t2 follows in the first TM, before the point where it lands (it overshoots its
# goal). t2's receptacle keeps its distance from the goal (57.5 mm) and is turned about the
# goal to the bearing where its clearance ring cuts 5 mm into t2's first-TM path in the probe
# run (`easy`'s rigid run, whose receptacle lay away from the path) while the TM's end stays
# >= 15 mm outside it:
#   bench/design_problem.py --problem easy --dlon paper3_swivel --sbend 2 0.1
#       --junction 0.2 0 0 --terminal 2 --depth 0.005 --out FILE
# So t2's clearance constraint binds while t1 is carried, for any model that predicts t2's
# motion. With the paper3 rule (receptacles away from the paths) no free terminal's
# constraint bound in any TM on paper3_swivel, and every model gave the same run.
name: easy
description: obstacle-free; only receptacles
dlon: paper3_swivel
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
  pose: [0.0601, 0.2288, 1.7508]
  r: 0.02
  offset: [-0.0556, -0.0146, 0.0]
obstacles: []
