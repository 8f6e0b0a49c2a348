# Defaults of the wam_bringup nodes (ROS 2 parameter-file layout).
bag_recorder:
  ros__parameters:
    # Bag directory to create; empty: must be given (-p output:=DIR).
    output: ""
    # Topics to record; the main job passes the system's recorded topics.
    topics: [""]
    # Subscription history depth per topic (1 kHz topics: deep enough for a slow disk).
    queue_depth: 1000
    # How often (s) to look for publishers of topics not yet recorded.
    discovery_period: 0.1
    # Period (s) of the recorded-message counts on /diagnostics.
    diagnostics_period: 1.0
