<?xml version="1.0"?>
<!-- cleanarena's simulated arm: a pedestal-mounted 5-DoF arm (base yaw, three pitch joints,
     nozzle roll) holding a vacuum nozzle. Frames follow URDF: a child link's frame is its
     joint frame. The nozzle's lower 3 cm is an open tube (a ring of boxes) so that debris can
     be sucked into the mouth; the link nozzle_mouth is the mouth centre, z out of the mouth.
     Lengths in metres, masses in kilograms, angles in radians. -->
<robot name="cleanarena_arm">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.475"/><mass value="20"/>
      <inertia ixx="1.5" ixy="0" ixz="0" iyy="1.5" iyz="0" izz="0.04"/></inertial>
    <collision><origin xyz="0 0 0.475"/><geometry><cylinder radius="0.06" length="0.95"/></geometry></collision>
  </link>

  <joint name="base_yaw" type="revolute">
    <parent link="base_link"/><child link="shoulder"/>
    <origin xyz="0 0 0.95" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="150" velocity="2.0"/>
  </joint>
  <link name="shoulder">
    <inertial><origin xyz="0 0 0.025"/><mass value="2.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0025"/></inertial>
    <collision><origin xyz="0 0 0.025"/><geometry><cylinder radius="0.05" length="0.05"/></geometry></collision>
  </link>

  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="150" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.225 0 0"/><mass value="2.0"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.034" iyz="0" izz="0.034"/></inertial>
    <collision><origin xyz="0.225 0 0"/><geometry><box size="0.45 0.05 0.05"/></geometry></collision>
  </link>

  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="2.7" effort="100" velocity="2.0"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.36 0.04 0.04"/></geometry></collision>
  </link>

  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm"/><child link="wrist"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="2.7" effort="50" velocity="3.0"/>
  </joint>
  <link name="wrist">
    <inertial><origin xyz="0.025 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/></inertial>
    <collision><origin xyz="0.02 0 0"/><geometry><box size="0.03 0.04 0.04"/></geometry></collision>
  </link>

  <joint name="nozzle_roll" type="revolute">
    <parent link="wrist"/><child link="nozzle"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="20" velocity="3.0"/>
  </joint>
  <link name="nozzle">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.00005"/></inertial>
    <!-- upper, closed part of the tube -->
    <collision><origin xyz="0 0 -0.035"/><geometry><cylinder radius="0.0185" length="0.07"/></geometry></collision>
    <!-- lower, open part: the mouth -->
    <collision>
      <origin xyz="0.01650 0.00000 -0.0850" rpy="0 0 0.00000"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.01167 0.01167 -0.0850" rpy="0 0 0.78540"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.00000 0.01650 -0.0850" rpy="0 0 1.57080"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.01167 0.01167 -0.0850" rpy="0 0 2.35619"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.01650 0.00000 -0.0850" rpy="0 0 3.14159"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.01167 -0.01167 -0.0850" rpy="0 0 3.92699"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.00000 -0.01650 -0.0850" rpy="0 0 4.71239"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.01167 -0.01167 -0.0850" rpy="0 0 5.49779"/>
      <geometry><box size="0.002 0.0147 0.03"/></geometry>
    </collision>
  </link>

  <joint name="mouth" type="fixed">
    <parent link="nozzle"/><child link="nozzle_mouth"/>
    <origin xyz="0 0 -0.10" rpy="3.14159265358979 0 0"/>
  </joint>
  <link name="nozzle_mouth"/>
</robot>
