<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_hybrid_control</name>
  <version>0.1.0</version>
  <description>Joint-space hybrid motion/force controller at 1 kHz (thesis ch. 4).</description>
  <maintainer email="wam-suite@example.org">WAM suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- Pinocchio: the 'pin' wheel from PyPI, or ros-jazzy-pinocchio on a ROS install. -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>wam_interfaces</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <!-- lockstep.py drives wam_sim's Simulator in-process (tests, benchmark, comparisons) -->
  <exec_depend>wam_sim</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
