# Figure 7 with the other common reading of the unknown stuck value: u2 holds the force it
# applied on the step before the fault (no stuck_at).  At 10 s, mid-plateau, that force is
# about 0 N: this model of the attitude carries no steady load.
name: lip_u2_hold
description: u2 stuck at the force it held at 10 s.
figure: 7
duration: 30.0
dt: 0.001
plant: paper
faults:
  - actuator: 2
    mode: lock_in_place
    at: 10.0
