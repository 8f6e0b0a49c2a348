<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_bringup</name>
  <version>0.1.0</version>
  <description>The WAM suite's node set, launch file, main job (plan, calibrate, execute a compliant-motion task on the simulator), rosbag2 recording and run analysis.</description>
  <maintainer email="wam-suite@example.org">WAM suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (PyPI, requirements/python.txt) writes and reads the rosbag2 MCAP files. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>wam_interfaces</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <exec_depend>wam_sim</exec_depend>
  <exec_depend>wam_planner</exec_depend>
  <exec_depend>wam_interp</exec_depend>
  <exec_depend>wam_drivers</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
