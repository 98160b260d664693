# Figure 6: loss of effectiveness in u2 (front rotor) at 10 s.
# lambda is not given by the paper; 0.5 (half the thrust lost) is our choice.
name: loe_u2
description: u2 keeps 50 % of its effectiveness from 10 s.
figure: 6
duration: 30.0
dt: 0.001
plant: paper
faults:
  - actuator: 2
    mode: loss_of_effectiveness
    effectiveness: 0.5
    at: 10.0
