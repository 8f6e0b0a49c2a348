# The suite's node set on the simulated WAM: the one list that the launch file
# (launch/sim.launch.py) and the main job (run_task) both read, so they cannot drift.
# Each node runs with its package's parameter file share/<package>/config/<package>.yaml
# (its section is named after the executable) plus the overrides the arguments below set.
# The main job starts the nodes in this order and waits for each to come up; the simulator
# (the loop's clock) comes last, so the controller holds the arm from its first cycle and the
# driver can enable its outputs at start-up (main_job overrides below).
nodes:
  - {package: wam_drivers, executable: stg_driver_node, class: "wam_drivers.stg_driver_node:StgDriverNode"}
  - {package: wam_drivers, executable: velocity_estimator_node, class: "wam_drivers.velocity_estimator_node:VelocityEstimatorNode"}
  - {package: wam_drivers, executable: jr3_node, class: "wam_drivers.jr3_node:Jr3Node"}
  - {package: wam_hybrid_control, executable: controller_node, class: "wam_hybrid_control.controller_node:ControllerNode"}
  - {package: wam_planner, executable: planner_node, class: "wam_planner.planner_node:PlannerNode"}
  - {package: wam_interp, executable: interp_node, class: "wam_interp.interp_node:InterpNode"}
  - {package: wam_sim, executable: sim_node, class: "wam_sim.sim_node:SimNode"}

# Process layouts: nodes listed in a group share one process (wam_bringup node_container,
# one EventsExecutor, loop messages between them delivered in-process), the others run in
# processes of their own. "single" (default) runs the whole 1 kHz loop, the simulator (the
# robot's stand-in) included, in one process and one thread: no message of the loop crosses
# a process, which at 1 kHz in real time missed 0.1-0.2 % of the cycles at normal priority
# against 0.8-13 % for "loop" (the loop's nodes in one process, the simulator in another);
# "separate" gives every node its own process. benchmarks/bench_system.py measures them.
layout: single
# The processes of these nodes form the 1 kHz loop: run_task --realtime-priority N and the
# system benchmark start them under SCHED_FIFO priority N (chrt -f N) where permitted.
loop_nodes: [sim_node, stg_driver_node, velocity_estimator_node, jr3_node, controller_node]
# While the loop runs in real time (run_task --timing-mode real_time, the launch file with
# timing_mode:=real_time, bench_system), hold this PM QoS CPU latency bound (µs) where
# permitted: idle CPUs then poll instead of halting, so the loop's wake-ups do not wait for
# a CPU to leave a sleep state (on a virtual machine: for the hypervisor). On this 2-core VM
# the loop missed 34-51 % of its cycles without it, 1.7-3.9 % with it. -1: no request.
cpu_latency_us: 0
layouts:
  single:
    loop: [stg_driver_node, velocity_estimator_node, jr3_node, controller_node, sim_node]
  loop:
    loop: [stg_driver_node, velocity_estimator_node, jr3_node, controller_node]
  separate: {}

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
    # Per value: further parameters. In lockstep a cycle lasts as long as the slowest node
    # needs (wall clock), so the wall-clock watchdogs get the time a loaded machine takes, and
    # the controller waits for each cycle's contact wrench (the JR3 chain joins the handshake).
    values:
      lockstep:
        controller_node: {state_timeout: 5.0, wrench_wait: 1.0}
        stg_driver_node: {command_timeout: 5.0}
      real_time: {}
  law:
    description: "control law: joint_space (Eq. 4.3.6), fisher (Eq. 4.3.17) or operational_space (§4.1)"
    default: joint_space
    choices: [joint_space, fisher, operational_space]
    sets: {controller_node: law}

# Parameters the main job sets on top (a launch-file user enables the driver with
# wam/driver/enable once the controller runs).
main_job:
  stg_driver_node: {enable_outputs_on_start: true}
