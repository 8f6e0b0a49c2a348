# Defaults of the wam_interp nodes (ROS 2 parameter-file layout).
interp_node:
  ros__parameters:
    # Quaternions whose norm differs from 1 by more than this are rejected; closer ones are
    # normalised.
    quaternion_norm_tolerance: 0.01
    # Upper bound on sample_times per request (each sample is three messages in the reply).
    max_sample_times: 100000
    # Period (s) of the rejection counts on /diagnostics.
    diagnostics_period: 1.0
