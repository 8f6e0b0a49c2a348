<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wam_planner</name>
  <version>0.1.0</version>
  <description>Optimal joint trajectories with the end-effector held on a surface: Newton's method on the discretized constrained variational problem, then constraint-preserving interpolation (thesis ch. 2).</description>
  <maintainer email="wam-suite@example.org">WAM suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- Pinocchio: the 'pin' wheel from PyPI, or ros-jazzy-pinocchio on a ROS install. -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>wam_interfaces</exec_depend>
  <exec_depend>wam_description</exec_depend>
  <exec_depend>wam_interp</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
