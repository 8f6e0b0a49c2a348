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
    command_timeout: 0.05
    # Period (s) of the driver status and rejection counts on /diagnostics.
    diagnostics_period: 1.0
