# Figure 8: loss of effectiveness in u1 (right rotor) at 10 s.
# lambda is not given by the paper; 0.5 is our choice, as for loe_u2.
name: loe_u1
description: u1 keeps 50 % of its effectiveness from 10 s.
figure: 8
duration: 30.0
dt: 0.001
plant: paper
faults:
  - actuator: 1
    mode: loss_of_effectiveness
    effectiveness: 0.5
    at: 10.0
