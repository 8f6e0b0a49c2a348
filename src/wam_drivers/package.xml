<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_drivers</name>
  <version>0.1.0</version>
  <description>ServoToGo/resolver motor I/O driver with simulated backend, Kalman joint velocity estimator, JR3 force node with gravity compensation and RLS payload calibration (thesis §4.5.1, appendix C).</description>
  <maintainer email="wam-suite@example.org">WAM suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- Pinocchio: the 'pin' wheel from PyPI, or ros-jazzy-pinocchio on a ROS install. -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>wam_interfaces</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- filterpy: the PyPI package (requirements/), no rosdep key. -->
  <exec_depend>python3-filterpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>wam_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
