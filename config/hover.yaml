# ROS 2 parameters of every hover_afsmc node, and the defaults of the offline simulator:
# the lowest layer of every run's configuration.  A parameter file of yours goes over it,
# a scenario over that, -p overrides over everything (hover_params resolves them into one
# file for every node; docs/configuration.md).
# Units, ranges and equation numbers: ros2 param describe, or hover_afsmc/core/params.py.
# Interpretations: docs/paper.md.
/**/plant_sim:
  ros__parameters:
    plant: paper              # parameter set: paper ((43) as printed) or quanser; every
                              # constant (J_phi, ..., K_faz) not given takes its value
    input_limit: 0.0          # N, per-rotor force limit, our reading of (13); 0 = none
    input_limit_mode: symmetric   # |F| <= limit, or one_sided: 0 <= F <= limit
    signed_drag: false        # friction -K w|w| instead of the printed -K w^2
    rig: ideal                # ideal (the paper's equations) or hardware (volts, amplifier,
                              # motor lag, encoders, filtered rates: docs/hardware.md)
    dt: 0.001                 # s, RK4 step (Section 4)
    timing_mode: lockstep     # lockstep (deterministic, /clock) or realtime (wall clock)
    scenario: ''              # scenario name or file; its faults are scheduled
    watchdog_timeout: 0.05    # s without a command before the safe input (realtime)
    status_period: 1.0        # s between steady fault_status messages
    duration: 0.0             # s of plant time, then exit 0; 0 = run until stopped
    faults: ['']              # scheduled at start: "{actuator: 2, mode: lock_in_place, at: 10.0}"
    start_delay: 0.5          # s after the subscribers match, before the first step
    wait_for_subscribers: 1   # matched state subscribers to wait for (controller, recorder)
    realtime_clock: false     # realtime: also publish /clock (one more message per step)
    realtime_priority: 80     # realtime: SCHED_FIFO priority of the process; 0 = normal

# A controller's model of the plant (plant, J_phi, ..., input_limit: what it designs and
# allocates with) is the plant's own unless its section gives other values.
/**/afsmc_controller:
  ros__parameters:
    dt: 0.001                 # s, control period
    k: [10.0, 10.0, 10.0]     # sliding-surface gain of (23), (46)
    gamma: 1.0                # (27)-(32), (46)
    tau: 0.001                # leakage of (32), (46)
    eta: 20.0                 # adaptation rate of (32), (46)
    c: [1.0, 1.0, 1.0]        # actuation gain of (20); not given by the paper
    surface: de_plus_k_e      # s = de + k e (standard); e_plus_k_de is (23) literally
    e_scale: 0.1              # rad, fuzzy input scaling of e (sets of (45) span +-1)
    de_scale: 1.0             # rad/s, fuzzy input scaling of de
    sdot_filter: 0.0          # s, low-pass on the backward-difference ds/dt of (32)
    update: before_output     # Euler step of (32) before the output (31); after_output
    anti_windup: true         # freeze (32)'s gradient on an axis beyond its bound of (13)
    sigma: 0.14               # width of the Gaussian sets (45)
    centers: [-1.0, -0.67, -0.33, 0.0, 0.33, 0.67, 1.0]   # centres of the sets (45)
    realtime_priority: 80     # realtime: SCHED_FIFO priority of the process; 0 = normal

/**/lqr_controller:
  ros__parameters:
    dt: 0.001
    gain: paper               # paper = (44) as printed; design = CARE on Q, R below on
                              # Quanser's model; plant = CARE on the plant it drives
    output: force             # force: the output is nu of (12); volts: nu = K_f, K_t x it
    Q: [150.0, 250.0, 250.0, 0.0, 10.0, 10.0]   # on [psi, theta, phi, dpsi, dtheta, dphi]
    R: [0.01, 0.01, 0.01]     # on [U_phi, U_theta, U_psi]
    b_roll: 0.424             # rad/s^2/V, l K_f / J of the design model
    b_pitch: 0.424
    b_yaw: 0.0327             # rad/s^2/V, K_t / J_psi
    K_f: 0.1188               # N/V, Quanser's thrust constant (output: volts)
    K_t: 0.0036               # N m/V, Quanser's thrust-torque constant (output: volts)
    realtime_priority: 80     # realtime: SCHED_FIFO priority of the process; 0 = normal

/**/lqi_controller:
  ros__parameters:
    dt: 0.001                 # designed on the linearization at rest of its model
    # Weights on [roll, pitch, yaw]; the defaults give the AFSMC's small-signal poles
    # (docs/paper.md, "A fair baseline").
    Q_int: [16153.0, 16153.0, 16153.0]   # on the integral of the angle error
    Q_angle: [323.06, 323.06, 323.06]    # on the angle error
    Q_rate: [0.191, 0.191, 1.056]        # on the rate error
    R: [0.01, 0.01, 0.01]                # on [U_phi, U_theta, U_psi]
    anti_windup: true         # hold an axis's integral while beyond its bound of (13)
    realtime_priority: 80     # realtime: SCHED_FIFO priority of the process; 0 = normal

/**/reference_generator:
  ros__parameters:
    dt: 0.001                 # s, publishing period
    amplitude: [2.0, 2.0, 0.0]   # deg, roll, pitch, yaw (Section 4)
    period: [8.0, 8.0, 8.0]      # s; not given by the paper (see README)
    phase: [0.0, 0.0, 0.0]       # s
    offset: [0.0, 0.0, 0.0]      # deg
    realtime_priority: 70     # realtime: SCHED_FIFO, below the plant and the controllers
