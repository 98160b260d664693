# Figure 7 under the input limit (13) as (13) means it: one-sided thrust,
# 0 <= F_i <= K_p w_max^2, with K_p w_max^2 = 1 N (w_max is not given by the paper).  The
# controllers allocate with the least common force that keeps every F_i >= 0; the
# anti-windup of AFSMC and LQI is on (their default).  u2 stuck at 0.5 N from 10 s.
name: lip_u2_limited
description: u2 stuck at 0.5 N from 10 s; one-sided thrust 0 <= F_i <= 1 N.
figure: 7
duration: 30.0
dt: 0.001
plant: paper
plant_overrides:
  input_limit: 1.0
  input_limit_mode: one_sided
faults:
  - actuator: 2
    mode: lock_in_place
    stuck_at: 0.5
    at: 10.0
