# The hardware rig as the report runs it: the bench's parts in the loop (plant_sim), and
# what each controller needs to work on them.  docs/hardware.md ("What the controllers
# get") gives each setting, why it is needed and what happens without it, measured.
#   run_experiment --params-file config/rigs/hardware.yaml --scenario lip_u2 ...
# A scenario's own values sit above this file; -p overrides above both.
/**/plant_sim:
  ros__parameters:
    rig: hardware             # volts, DAC and amplifier, motor lag, encoders, rate filter

/**/afsmc_controller:
  ros__parameters:
    # (20)'s actuation gain per axis (the paper gives none): the yaw loop at the roll and
    # pitch loops' crossover, c_psi = l J_psi / J_phi = 0.393, instead of 2.5 times it,
    # above what Quanser's 20 Hz rate filter and the motor lag leave of phase.
    c: [1.0, 1.0, 0.393]
    # Leakage of (32), 50 times (46)'s: without it the fuzzy weights drift under the
    # encoders' quantization cycle and the commands grow step after step.
    tau: 0.05
    sdot_filter: 0.0          # none: the rates come filtered; a low-pass on ds/dt adds lag
    anti_windup: true         # the voltage limit, known as a force limit (2.85 N per rotor)

/**/lqr_controller:
  ros__parameters:
    output: volts             # (44) at its design gain: it was designed on volts

/**/lqi_controller:
  ros__parameters:
    # The AFSMC's small-signal PID with the yaw gain above (matched bandwidth, as on the
    # ideal rig): Q_int = r K_i^2, Q_angle = r (K_p^2 - 2 K_i K_d), Q_rate = r (K_d^2 -
    # 2 K_p / b) with K_p, K_i, K_d of the AFSMC's c, b the axis's input gain.
    Q_int: [16153.0, 16153.0, 2494.8]
    Q_angle: [323.06, 323.06, 49.896]
    Q_rate: [0.191, 0.191, 0.0297]
    anti_windup: true         # hold an axis's integral while beyond the voltage limit
