<?xml version="1.0"?>
<!--
  Rotary (tower) crane of Blajer & Kolodziejczyk, Fig. 1, with the data of section 6.2 as nominal values.

  Joint names are the paper's coordinate symbols; crane_sim maps them by name, never by position:
    phi     revolute about world z            bridge (girder) slewing angle        [rad]
    s       prismatic along the girder x       trolley position on the girder       [m]
    theta1  revolute about -x of the trolley   first rope swing angle               [rad]
    theta2  revolute about -y after theta1     second rope swing angle              [rad]
    l       prismatic along -z after theta2    rope (hoist) length                  [m]
  so that the rope direction in the girder frame is R_x(-theta1) R_y(-theta2) [0, 0, -1] and the load
  position is eq. (2.7). The girder plane is z = 0; the ground is at z = -10 m.

  Inertial data: the bridge carries J_b = 480 kg m^2 about the slewing axis (its centre of mass on
  the axis, so its mass does not enter the dynamics); the trolley (m_t = 10 kg) and the load
  (m = 100 kg) are point masses, the rope links are massless, as in the paper's model (2.1).
  The winch inertia J_w = 0.1 kg m^2 (r_w = 0.1 m) is not a link: crane_sim adds it as rotor
  inertia J_w / r_w^2 on the hoist joint l.  All inertias satisfy the triangle inequality.

  Inputs u = [M_b, F, M_w] (eq. 2.9) are the transmissions at the end: the actuator's name is the
  input's name; the winch's mechanicalReduction 1 / r_w = 10 turns the torque M_w into the force
  M_w / r_w on l, and its rotorInertia is J_w (crane_sim's extension of the ROS transmission).
-->
<robot name="rotary_crane">
  <material name="tower_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="crane_yellow"><color rgba="0.95 0.75 0.10 1.0"/></material>
  <material name="trolley_orange"><color rgba="0.90 0.40 0.10 1.0"/></material>
  <material name="hook_dark"><color rgba="0.20 0.20 0.22 1.0"/></material>
  <material name="load_blue"><color rgba="0.15 0.35 0.80 1.0"/></material>

  <link name="tower">
    <visual>
      <origin xyz="0 0 -5.0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.35" length="10.0"/></geometry>
      <material name="tower_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -10.1" rpy="0 0 0"/>
      <geometry><box size="3.0 3.0 0.2"/></geometry>
      <material name="tower_grey"/>
    </visual>
  </link>

  <joint name="phi" type="revolute">
    <parent link="tower"/>
    <child link="bridge"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566" upper="12.566" effort="1e5" velocity="2.0"/>
  </joint>

  <link name="bridge">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500.0"/>
      <inertia ixx="10.0" ixy="0" ixz="0" iyy="470.0" iyz="0" izz="480.0"/>
    </inertial>
    <visual>
      <origin xyz="3.5 0 0.35" rpy="0 0 0"/>
      <geometry><box size="13.0 0.35 0.35"/></geometry>
      <material name="crane_yellow"/>
    </visual>
    <visual>
      <origin xyz="0 0 1.4" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 2.4"/></geometry>
      <material name="crane_yellow"/>
    </visual>
    <visual>
      <origin xyz="-2.5 0 0.1" rpy="0 0 0"/>
      <geometry><box size="1.0 1.2 0.9"/></geometry>
      <material name="tower_grey"/>
    </visual>
  </link>

  <joint name="s" type="prismatic">
    <parent link="bridge"/>
    <child link="trolley"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.5" upper="9.8" effort="1e4" velocity="2.0"/>
  </joint>

  <link name="trolley">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.6 0.6 0.2"/></geometry>
      <material name="trolley_orange"/>
    </visual>
  </link>

  <joint name="theta1" type="revolute">
    <parent link="trolley"/>
    <child link="rope_swing1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="5.0"/>
  </joint>

  <link name="rope_swing1"/>

  <joint name="theta2" type="revolute">
    <parent link="rope_swing1"/>
    <child link="rope_swing2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="5.0"/>
  </joint>

  <link name="rope_swing2"/>

  <joint name="l" type="prismatic">
    <parent link="rope_swing2"/>
    <child link="load"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.3" upper="9.8" effort="1e4" velocity="2.0"/>
  </joint>

  <link name="load">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="100.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.3"/></geometry>
      <material name="hook_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.5 0.5 0.4"/></geometry>
      <material name="load_blue"/>
    </visual>
  </link>

  <transmission name="bridge_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="phi"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="M_b"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="trolley_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="s"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="F"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="winch">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="M_w">
      <mechanicalReduction>10</mechanicalReduction>  <!-- 1 / r_w: the drum radius r_w = 0.1 m -->
      <rotorInertia>0.1</rotorInertia>                <!-- J_w [kg m^2] -->
    </actuator>
  </transmission>
</robot>
