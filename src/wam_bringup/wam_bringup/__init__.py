"""wam_bringup: the suite's node set, launch file, main job, rosbag2 recording and analysis."""
