# The suite's node set on the simulated WAM: the one list that the launch file
# (launch/sim.launch.py) and the main job (run_task) both read, so they cannot drift.
# Each node runs with its package's parameter file share/<package>/config/<package>.yaml
# (its section is named after the executable) plus the overrides the arguments below set.
nodes:
  - {package: wam_sim, executable: sim_node}
  - {package: wam_drivers, executable: stg_driver_node}
  - {package: wam_drivers, executable: velocity_estimator_node}
  - {package: wam_drivers, executable: jr3_node}
  - {package: wam_hybrid_control, executable: controller_node}
  - {package: wam_planner, executable: planner_node}
  - {package: wam_interp, executable: interp_node}

# Launch arguments (ros2 launch wam_bringup sim.launch.py NAME:=VALUE) and main-job options:
# each sets the listed parameter of the listed nodes.
arguments:
  payload:
    description: "probe on the JR3: pawn (plane and sphere tasks, §4.4) or dumbbell (two walls, §4.5)"
    default: pawn
    choices: [pawn, dumbbell]
    sets: {sim_node: payload, jr3_node: payload, controller_node: payload, planner_node: payload}
  timing_mode:
    description: "lockstep (deterministic, as fast as the loop runs) or real_time (1 kHz wall clock)"
    default: lockstep
    choices: [lockstep, real_time]
    sets: {sim_node: timing_mode}
  law:
    description: "control law: joint_space (Eq. 4.3.6), fisher (Eq. 4.3.17) or operational_space (§4.1)"
    default: joint_space
    choices: [joint_space, fisher, operational_space]
    sets: {controller_node: law}
