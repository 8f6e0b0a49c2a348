<?xml version="1.0"?>
<robot name="wam4_pawn">
  <link name="wam_base" />
  <joint name="wam_j1" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="wam_base" />
    <child link="wam_link1" />
    <axis xyz="0 0 1" />
    <limit lower="-2.6" upper="2.6" effort="75.6" velocity="2.386" />
    <dynamics damping="1.2716" friction="0" />
  </joint>
  <link name="wam_link1">
    <inertial>
      <origin xyz="-0.00443 -0.0006599999999999925 -0.12189" rpy="-1.5707963267948966 0.0 0.0" />
      <mass value="10.7677" />
      <inertia ixx="0.13488033" ixy="-0.00213041" ixz="-0.00012485" iyy="0.11328369" iyz="0.00068555" izz="0.0904633" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_j2" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
    <parent link="wam_link1" />
    <child link="wam_link2" />
    <axis xyz="0 0 1" />
    <limit lower="-2.0" upper="2.0" effort="101.7" velocity="3.548" />
    <dynamics damping="1.1506" friction="0" />
  </joint>
  <link name="wam_link2">
    <inertial>
      <origin xyz="-0.00237 -0.015419999999999998 0.03106" rpy="1.5707963267948966 0.0 0.0" />
      <mass value="3.8749" />
      <inertia ixx="0.02140958" ixy="0.00027172" ixz="2.461e-05" iyy="0.01377875" iyz="-0.0018192" izz="0.01558906" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_j3" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="wam_link2" />
    <child link="wam_link3" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8" upper="2.8" effort="60.54" velocity="5.96" />
    <dynamics damping="0.4077" friction="0" />
  </joint>
  <link name="wam_link3">
    <inertial>
      <origin xyz="0.006739999999999996 3.0000000000012706e-05 0.34249000000000007" rpy="-1.5707963267948966 0.0 0.0" />
      <mass value="1.8023" />
      <inertia ixx="0.05911077" ixy="-0.00249612" ixz="7.38e-06" iyy="0.0032455" iyz="-1.767e-05" izz="0.05927043" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0.0225 0.0 0.275" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.06" length="0.551837838499681" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0225 0.0 0.275" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.06" length="0.551837838499681" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_j4" type="revolute">
    <origin xyz="0.045 0.0 0.55" rpy="-1.5707963267948966 0.0 0.0" />
    <parent link="wam_link3" />
    <child link="wam_link4" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="3.141592653589793" effort="28.8" velocity="5.568" />
    <dynamics damping="0.2336" friction="0" />
  </joint>
  <link name="wam_link4">
    <inertial>
      <origin xyz="-0.03405 -0.14054 -2.9999999999991395e-05" rpy="1.5707963267948966 0.0 0.0" />
      <mass value="1.0651" />
      <inertia ixx="0.01848577" ixy="2.19e-06" ixz="-0.00160868" iyy="0.01891658" iyz="5.15e-06" izz="0.00197517" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="-0.0225 -0.175 0.0" rpy="1.5707963267948966 0.0 -0.12786991855999988" />
      <geometry>
        <cylinder radius="0.06" length="0.35288099977187776" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="0.06" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.0225 -0.175 0.0" rpy="1.5707963267948966 0.0 -0.12786991855999988" />
      <geometry>
        <cylinder radius="0.06" length="0.35288099977187776" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_tool_plate_joint" type="fixed">
    <origin xyz="-0.045 -0.35 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="wam_link4" />
    <child link="wam_tool_plate" />
  </joint>
  <link name="wam_tool_plate" />
  <joint name="jr3_sensor_joint" type="fixed">
    <origin xyz="0.0 0.0 0.0127" rpy="0.0 0.0 0.0" />
    <parent link="wam_tool_plate" />
    <child link="jr3_sensor" />
  </joint>
  <link name="jr3_sensor">
    <inertial>
      <origin xyz="0.0 0.0 -0.00635" rpy="0.0 0.0 0.0" />
      <mass value="0.15" />
      <inertia ixx="4.4100500000000016e-05" ixy="0.0" ixz="0.0" iyy="4.4100500000000016e-05" iyz="0.0" izz="8.416875000000001e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 -0.00635" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0335" length="0.0127" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 -0.00635" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0335" length="0.0127" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_probe_joint" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="jr3_sensor" />
    <child link="wam_probe" />
  </joint>
  <link name="wam_probe">
    <inertial>
      <origin xyz="0.0 0.0 0.020250003500000002" rpy="0.0 0.0 0.0" />
      <mass value="0.2" />
      <inertia ixx="0.00016321223592856424" ixy="0.0" ixz="0.0" iyy="0.00016321223592856424" iyz="0.0" izz="6.96528e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.008" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.03" length="0.016" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0.0 0.0 0.060017" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.006" length="0.084" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.008" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.03" length="0.016" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0 0.0 0.060017" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.006" length="0.084" />
      </geometry>
    </collision>
  </link>
  <joint name="wam_tip_joint" type="fixed">
    <origin xyz="0.0 0.0 0.102" rpy="0.0 0.0 0.0" />
    <parent link="wam_probe" />
    <child link="wam_tip" />
  </joint>
  <link name="wam_tip" />
</robot>
