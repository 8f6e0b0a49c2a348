# Defaults of the wam_sim nodes (ROS 2 parameter-file layout). SI units.
sim_node:
  ros__parameters:
    # Probe on the JR3 sensor: "pawn" (plane contact, §4.4) or "dumbbell" (dual walls, §4.5).
    payload: pawn
    # "lockstep": cycle k is integrated only when the command for cycle k arrived, so results
    # depend on nothing but the commands. "real_time": stepped on absolute wall-clock deadlines
    # (k T after the start or reset), missed periods caught up, lost ones counted.
    timing_mode: lockstep
    # Control period (s). The thesis' WAM was sampled at 0.955 ms.
    control_period: 0.001
    # RK4 sub-steps per control period (at least; a compliant contact raises it as needed).
    substeps: 1
    gravity: true
    # Natural frequency (rad/s) of the critically damped Baumgarte drift stabilisation.
    baumgarte_frequency: 100.0
    # Newton's coefficient of restitution of rigid impacts (0: plastic, 1: elastic).
    restitution: 0.0
    # Lockstep: 0 waits indefinitely for the command of cycle k (deterministic). > 0: with no
    # valid command after this time (s), integrate cycle k with the last accepted command held
    # (the card's DACs hold their output), counted as a stale-command step.
    command_timeout: 0.0
    # While a cycle waits for its command (lockstep; real time: the warm-up), republish its
    # sensors every resend_period (s), in case a best-effort message was lost (counted as
    # waits).
    resend_period: 0.02
    # Real time: the first cycles run in lockstep (each waits for its command), then the
    # wall-clock schedule starts: the loop's start-up is no missed cycle. 0: the schedule
    # starts at start-up (the arm falls until commanded).
    warmup_cycles: 100
    # Joint configuration (rad) at start-up.
    initial_positions: [0.1, 0.9, 0.2, 1.5]
    # Seed (>= 0) of the torque-noise and sensor-noise streams (restarted at every reset) and of
    # the random encoder power-up offsets.
    seed: 0
    # Encoder counter values at the zero motor angle, one per motor in [0, 2^24); -1: random
    # (from seed), as after a power-up. A driver homes (README: homing contract).
    encoder_offsets: [-1, -1, -1, -1]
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
    # Model mismatch: the simulated plant differs from wam_description's model (which the
    # controllers use) by these factors and errors. Link masses (CoM kept) and rotational
    # inertias about the CoM per link, drive-train armature per joint, probe mass (kg) and
    # CoM (m, jr3_sensor frame). Friction errors: viscous_friction_scale, coulomb_friction.
    model_mismatch:
      link_mass_scale: [1.0, 1.0, 1.0, 1.0]
      link_inertia_scale: [1.0, 1.0, 1.0, 1.0]
      armature_scale: [1.0, 1.0, 1.0, 1.0]
      payload_mass_error: 0.0
      payload_com_error: [0.0, 0.0, 0.0]
    # Rate (Hz of sim time) of /tf (the joints' link transforms); 0 turns /tf off.
    tf_publish_rate: 100.0
    # Period (s) of the rejection and timing counts on /diagnostics.
    diagnostics_period: 1.0
