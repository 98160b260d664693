# The paper's claim that the method "does not need accurate system parameters", on the
# bench's own constants: parameter_mismatch_bench.yaml on the `quanser` plant set (the
# Hover's yaw ratio K_t/K_f = 0.030 m, no gyroscopic term), in the plant and in every
# controller's model, instead of the scenario files' `paper` set.
#
# The plant's inertias, rotor arm, lift and drag coefficients are off from the values the
# controllers allocate and design with, by a mismatch level of 0 to 50 %, each parameter in a
# random direction (exactly +level or -level); a random fault (loss of effectiveness or a
# stuck rotor, on any rotor) arrives at a random time, reference transients included, and
# at least 10 s before the end, so that a recovery has the time to show.
# The report judges the claim level by level (campaign report DIR).
name: parameter_mismatch_bench_quanser
description: >
  On the hardware rig and the bench's own constants (the quanser plant set), with the bench's controller settings: the plant's J_phi, J_theta, J_psi, l, K_p and C_D each off by the mismatch level (0-50 %)
  from the controllers' model, in a random direction; one random fault (loss of
  effectiveness 0.25-0.75 or lock-in-place at -0.5..0.5 N, any rotor) at a random time in
  2-20 s.
scenario: normal
# The bench: the hardware rig with its own controller settings (docs/hardware.md).
params_files: [rigs/hardware.yaml]
overrides: ['plant_sim:plant:=quanser']   # the plant set, which the controllers' models follow
controllers: [afsmc, lqr]
samples: 100            # per mismatch level: 600 samples, 1200 runs (and their healthy twins)
seed: 20
duration: 30.0
traces: 300             # the first 300 samples keep a trajectory every 10 ms (envelopes)
trace_dt: 0.01
vary:
  mismatch.level: {dist: grid, values: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]}
  mismatch.J_phi: {dist: choice, values: [-1.0, 1.0]}
  mismatch.J_theta: {dist: choice, values: [-1.0, 1.0]}
  mismatch.J_psi: {dist: choice, values: [-1.0, 1.0]}
  mismatch.l: {dist: choice, values: [-1.0, 1.0]}
  mismatch.K_p: {dist: choice, values: [-1.0, 1.0]}
  mismatch.C_D: {dist: choice, values: [-1.0, 1.0]}
  fault.mode: {dist: choice, values: [loe, lip]}
  fault.actuator: {dist: choice, values: [1, 2, 3, 4]}
  fault.effectiveness: {dist: uniform, low: 0.25, high: 0.75}
  fault.stuck_at: {dist: uniform, low: -0.5, high: 0.5}
  fault.at: {dist: uniform, low: 2.0, high: 20.0}
