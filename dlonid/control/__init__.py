"""Planning and control of DLON installation (paper SIV, docs/methods.md#install-dlon): constraint
values c(y),
SELECT, the TM-MPC and Install-DLON (Algorithm 1) in closed loop with the simulator."""
