# Figure 7: lock-in-place of u2 (front rotor) at 10 s.
# The stuck value is not given by the paper; we lock u2 at 0.5 N, a force of the size
# the controllers command during a 2 deg step.  Omit stuck_at to hold the last force.
name: lip_u2
description: u2 stuck at 0.5 N from 10 s.
figure: 7
duration: 30.0
dt: 0.001
plant: paper
faults:
  - actuator: 2
    mode: lock_in_place
    stuck_at: 0.5
    at: 10.0
