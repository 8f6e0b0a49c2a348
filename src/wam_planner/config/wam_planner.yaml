# Defaults of the wam_planner nodes (ROS 2 parameter-file layout).
planner_node:
  ros__parameters:
    # Robot model (wam_description payload: "pawn" or "dumbbell").
    payload: pawn
    # n of the final Newton round when a request leaves time_partitions at 0, and the
    # largest n a request may ask for (A2.2 doubles n up to it).
    default_time_partitions: 64
    max_time_partitions: 1024
    # Sample period (s) when a request leaves sample_period at 0, and the largest number of
    # samples one reply may hold.
    default_sample_period: 0.001
    max_samples: 1000000
    # Start/goal may be this far (m) off the surface without project_endpoints (they are
    # then moved onto it); farther ones are rejected.
    surface_tolerance: 1.0e-6
    # A plane normal whose length differs from 1 by at most this is normalised.
    normal_tolerance: 1.0e-3
    # Largest end-effector speed (m/s) normal to the surface allowed in the boundary velocities.
    tangent_tolerance: 1.0e-6
    # Newton: ‖∇J̃′‖ tolerance at the final n and iteration budget per Newton solve.
    newton_tolerance: 1.0e-8
    newton_max_iterations: 60
    # Newton: iteration budget of the fallback solves at the final n (other initial curves).
    newton_direct_max_iterations: 300
    # Eq. 2.4.10 correction: stop when every sample is this close (m) to the surface path.
    interpolation_tolerance: 1.0e-9
    # Time scaling keeps joint speeds within this fraction of the model's velocity limits.
    velocity_limit_fraction: 1.0
    # Period (s) of the rejection counts on /diagnostics.
    diagnostics_period: 1.0
