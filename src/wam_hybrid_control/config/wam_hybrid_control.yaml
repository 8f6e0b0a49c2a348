# Parameters of wam_hybrid_control's nodes (standard ROS 2 parameter file; the only place the
# defaults live). Override with --ros-args -p name:=value or --params-file.
controller_node:
  ros__parameters:
    payload: pawn                  # probe on the JR3: pawn (plane, §4.4) or dumbbell (walls, §4.5)
    control_period: 0.001          # s: state stamps are t_k = k T (cycle k = stamp / T)
    law: joint_space               # joint_space (Eq. 4.3.6) | fisher (Eq. 4.3.17) | operational_space (§4.1)
    # joint-space laws: per-joint gains of Eq. 4.3.6
    kp: [400.0, 400.0, 400.0, 400.0]       # 1/s²
    kv: [40.0, 40.0, 40.0, 40.0]           # 1/s
    ki: [20.0, 20.0, 20.0, 20.0]           # 1/s (force integral)
    integral_limit: [5.0, 5.0, 5.0, 5.0]   # N·m: anti-windup bound of |K_i ∫|
    # operational-space law: gains per twist / wrench component [x y z rx ry rz]
    task_kp: [400.0, 400.0, 400.0, 400.0, 400.0, 400.0]
    task_kv: [40.0, 40.0, 40.0, 40.0, 40.0, 40.0]
    task_ki: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    task_integral_limit: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    torque_limit: [60.0, 80.0, 50.0, 25.0] # N·m: commands saturate here (<= the cable limits)
    hold_kp: [400.0, 400.0, 400.0, 400.0]  # 1/s²: holding a pose with no goal (or after an abort)
    hold_kv: [40.0, 40.0, 40.0, 40.0]      # 1/s
    stale_cycles: 20               # a contact goal aborts when the newest wrench is older (cycles)
    wrench_wait: 0.0               # s: a contact goal's state waits this long for its cycle's wrench (0: never)
    state_timeout: 0.1             # s (wall clock) without a joint state: a running goal aborts
    max_force: 40.0                # N: a contact force beyond it aborts the goal
    contact_loss_force: 0.5        # N: normal force below it while pressing is wanted ...
    contact_loss_cycles: 20        # ... for this many cycles: contact lost, the goal aborts
    start_tolerance: 0.02          # rad: the goal's first point must be this near the state
    consistency_tolerance: 0.001   # relative residual of Jᵀ f_cd ∈ N_j (Eq. 4.3.23) accepted
    feedback_cycles: 20            # action feedback every this many cycles
    diagnostics_period: 1.0        # s
