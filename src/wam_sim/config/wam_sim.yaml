# Defaults of the wam_sim nodes (ROS 2 parameter-file layout). SI units.
sim_node:
  ros__parameters:
    # Probe on the JR3 sensor: "pawn" (plane contact, §4.4) or "dumbbell" (dual walls, §4.5).
    payload: pawn
    # "lockstep": cycle k+1 is integrated only after the command for cycle k arrived (or the
    # command timeout passed), so results do not depend on CPU load. "real_time": free-running
    # at the wall-clock rate, overruns counted.
    timing_mode: lockstep
    # Control period (s). The thesis' WAM was sampled at 0.955 ms.
    control_period: 0.001
    # RK4 sub-steps per control period (more for stiff compliant contacts).
    substeps: 1
    gravity: true
    # Natural frequency (rad/s) of the critically damped Baumgarte drift stabilisation.
    baumgarte_frequency: 100.0
    # Lockstep: with no valid command for cycle k after this time (s), integrate cycle k with
    # the last accepted command held (the card's DACs hold their output), and count it.
    command_timeout: 0.5
    # Lockstep: while waiting, republish the sensors of cycle k this often (s), in case a
    # best-effort message was lost.
    resend_period: 0.02
    # Joint configuration (rad) at start-up.
    initial_positions: [0.1, 0.9, 0.2, 1.5]
    # Seed of the torque-noise and sensor-noise streams (restarted at every reset).
    seed: 0
    # Commands with |I| above this (A) are rejected (the motors' peak torque 6.31 N·m / K_t).
    command_limit: 13.8
    # Scale of the joint viscous friction of wam4.yaml (derived_joint_viscous_diag).
    viscous_friction_scale: 1.0
    # Joint Coulomb friction (N·m); wam4.yaml has no published value: these are our choice.
    coulomb_friction: [0.3, 0.3, 0.2, 0.1]
    # Speed (rad/s) below which the Coulomb friction is smoothed (tanh).
    coulomb_smoothing_speed: 0.01
    # Mechanical joint stops at the limits of wam4.yaml: spring (N·m/rad) and damper (N·m·s/rad)
    # acting beyond a limit.
    joint_stop_stiffness: 2000.0
    joint_stop_damping: 20.0
    # Motor torque ripple, Eq. C.1.1: f1 = K_t * fraction * sin(periods1 * theta),
    # f2 = cogging_torque * sin(periods2 * theta) (N·m at the motor).
    ripple:
      fluctuation_fraction: 0.04
      fluctuation_periods: 6
      cogging_torque: 0.005
      cogging_periods: 24
    # White-noise joint torque disturbance (N·m, standard deviation per cycle), §4.4.
    torque_noise_std: [0.1, 0.1, 0.1, 0.05]
    # JR3 raw wrench bias [fx fy fz tx ty tz] (N, N·m) and white noise standard deviation.
    sensor_bias: [0.8, -0.5, 1.2, 0.02, -0.015, 0.005]
    sensor_noise_std: [0.05, 0.05, 0.08, 0.002, 0.002, 0.002]
    # Disturbances switched on at start-up (SetDisturbances changes them).
    disturbances:
      torque_ripple: false
      joint_friction: true
      torque_noise: false
      sensor_noise: false
    # Period (s) of the rejection and timing counts on /diagnostics.
    diagnostics_period: 1.0
