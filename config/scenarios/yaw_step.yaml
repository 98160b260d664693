# Figure 5's yaw claim, made testable.  The paper's yaw reference has amplitude 0 deg, and
# with J_phi = J_theta (a7 = 0 in (17)) and L L^- = I, psi = dpsi = 0 is then an invariant
# set: yaw never moves under either controller.  Here yaw gets the same 2 deg, 8 s square
# wave as roll and pitch.
name: yaw_step
description: Healthy plant, 2 deg square waves on roll, pitch and yaw.
figure: 5
duration: 30.0
dt: 0.001
plant: paper
reference:
  amplitude: [2.0, 2.0, 2.0]
faults: []
