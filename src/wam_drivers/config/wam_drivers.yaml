# Defaults of the wam_drivers nodes (ROS 2 parameter-file layout). SI units.
stg_driver_node:
  ros__parameters:
    # "simulated": the emulated ServoToGo card, fed by sim_node's encoder counts, its DAC
    # writes sent as motor current commands (lockstep with sim_node). "hardware": the real
    # card through /dev/port, cycles on a wall-clock timer (untested on a real card).
    backend: simulated
    # Card base address (set by the card's jumpers: 0x200 + 0x20 i), decimal: 512 = 0x200.
    card_base_address: 512
    # Model (1 or 2) of the emulated card.
    emulated_card_model: 2
    # Port I/O device of the hardware backend.
    port_device: /dev/port
    # Hardware backend: cycle period (s); joint states are stamped t_k = k T.
    control_period: 0.001
    # Joint angles (rad) of the arm when the driver starts (homing: the counters are
    # incremental). Default: sim_node's initial_positions.
    home_positions: [0.1, 0.9, 0.2, 1.5]
    # Amplifier gain (A/V): DAC volts to motor current. Not published for the WAM's
    # amplifiers; 1 A/V puts the cable-limit currents (3.94 A) well inside +-10 V.
    amplifier_gain: 1.0
    # Motor currents are clamped to this fraction of the cable-limit currents (wam4.yaml).
    current_limit_fraction: 1.0
    # Outputs start disabled unless true (then the watchdog is armed from the first cycle).
    enable_outputs_on_start: false
    # Watchdog: this many consecutive cycles without a fresh, valid torque command trip it
    # (zero currents until re-enabled); missed cycles before that hold the last command.
    watchdog_cycles: 10
    # Lockstep: a cycle whose command has not arrived after this time (s) is answered
    # without it (a missed cycle), so a dead controller cannot stall the simulation.
    command_timeout: 0.1
    # Period (s) of the driver status and rejection counts on /diagnostics.
    diagnostics_period: 1.0
    # Motor torque ripple table (thesis §C.1, written by identify_ripple) fed forward: the
    # predicted ripple is subtracted from each command before the current clamp. Empty: off.
    # A bad file (other motor count or counts/rev, non-finite values) is logged, counted and
    # ignored: the driver runs uncompensated.
    ripple_table_file: ""

velocity_estimator_node:
  ros__parameters:
    # kalman_cv: the thesis' filter (Eqs. C.2.1-C.2.2, white acceleration); kalman_ca:
    # constant acceleration (white jerk); polynomial_fit: causal sliding least-squares fit.
    # Default from benchmarks/bench_estimator.py: kalman_ca (RMS ~7.8x below finite
    # differences on a 1 Hz sinusoid, ~3x with a velocity step, lag at 1 Hz ~4 us).
    estimator: kalman_ca
    # Kalman measurement noise per motor: quantization = q^2/12 (the driver reports count
    # centres); thesis = theta_m^2/3 (the thesis' "theta_m/3").
    measurement_noise: quantization
    # Per motor intensity of the white acceleration (rad^2/s^3) of kalman_cv.
    kalman_cv:
      process_noise: [100.0, 100.0, 100.0, 100.0]
    # Per motor intensity of the white jerk (rad^2/s^5) of kalman_ca.
    kalman_ca:
      process_noise: [100000.0, 100000.0, 100000.0, 100000.0]
    polynomial_fit:
      window: 15
      degree: 2
    # Sample period (s) assumed until two stamps have been seen (then the actual one).
    nominal_period: 0.001
    # A gap between input stamps longer than this (s) restarts the filter.
    max_gap: 0.05
    diagnostics_period: 1.0

jr3_node:
  ros__parameters:
    # Probe on the sensor: pawn or dumbbell (must match sim_node's payload).
    payload: pawn
    # Calibration file loaded at start and written by wam/ft/calibrate; empty:
    # $ROS_HOME/wam_drivers/jr3_calibration_<payload>.yaml (ROS_HOME defaults to ~/.ros).
    calibration_file: ""
    # Without a calibration file: the thesis' payload (Eqs. C.3.2-C.3.5) and zero bias.
    default_mass: 0.2
    default_mass_com: [0.0, 0.0, 0.00405]
    default_bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # A reading pairs with the joint state whose stamp is within this (s) of its own.
    stamp_tolerance: 0.0005
    # Noise std of the raw reading [fx fy fz tx ty tz] (N, N·m): calibration weights and the
    # fit check (sim_node's sensor_noise_std).
    noise_std: [0.05, 0.05, 0.08, 0.002, 0.002, 0.002]
    calibration:
      # Readings at rest needed (a request's min_samples 0 means this).
      min_samples: 2000
      # Collection time limit (s) (a request's timeout 0 means this).
      timeout: 60.0
      # Largest accepted condition number of the Jacobi-scaled information matrix (a good
      # pose set gives ~3; poses that leave a parameter unobservable give > 1e6).
      max_condition: 100.0
      # Largest accepted RMS fit residual in units of noise_std (a good fit gives ~1).
      max_normalized_residual: 2.0
      # A reading counts as taken at rest when no joint moved faster than max_joint_speed
      # (rad/s) over the last still_window samples (Eq. C.3.1 neglects inertia).
      still_window: 50
      max_joint_speed: 0.01
    diagnostics_period: 1.0
