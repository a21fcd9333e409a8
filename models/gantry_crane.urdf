<?xml version="1.0"?>
<!--
  Overhead (gantry) crane: a bridge travelling along x on two runway rails, a trolley travelling
  along y on the bridge, two swing joints of the rope and a hoist, ending in the load link.

  Joints (crane_sim reads their roles from the tree, not from these names):
    bridge   prismatic along x          bridge position on the runway            [m]
    trolley  prismatic along y          trolley position on the bridge           [m]
    theta1   revolute about -x          first rope swing angle                   [rad]
    theta2   revolute about -y          second rope swing angle                  [rad]
    hoist    prismatic along -z         rope (hoist) length                      [m]
  so that, as for the rotary crane, the rope direction in the trolley frame is
  R_x(-theta1) R_y(-theta2) [0, 0, -1]. The rails are in the plane z = 0, the ground at z = -8 m.

  Inertial data: bridge 800 kg, trolley 50 kg, load (hook and payload) 200 kg as a point mass on
  the rope; the rope links are massless. No damping.

  Inputs u = [F_x, F_y, M_w] (the transmissions at the end): the bridge and trolley drive forces,
  and the winch torque M_w on a drum of radius r_w = 0.1 m (mechanicalReduction 1 / r_w) with
  J_w = 0.1 kg m^2 (rotorInertia, crane_sim's extension of the ROS transmission).
-->
<robot name="gantry_crane">
  <material name="steel_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="ground_green"><color rgba="0.35 0.45 0.30 1.0"/></material>
  <material name="crane_yellow"><color rgba="0.95 0.75 0.10 1.0"/></material>
  <material name="trolley_orange"><color rgba="0.90 0.40 0.10 1.0"/></material>
  <material name="hook_dark"><color rgba="0.20 0.20 0.22 1.0"/></material>
  <material name="load_blue"><color rgba="0.15 0.35 0.80 1.0"/></material>

  <link name="runway">
    <visual>  <!-- the ground slab -->
      <origin xyz="12 5 -8.1" rpy="0 0 0"/>
      <geometry><box size="28 14 0.2"/></geometry>
      <material name="ground_green"/>
    </visual>
    <visual>  <!-- rail at y = -0.5 -->
      <origin xyz="12 -0.5 0.1" rpy="0 0 0"/>
      <geometry><box size="25 0.3 0.2"/></geometry>
      <material name="steel_grey"/>
    </visual>
    <visual>  <!-- rail at y = 10.5 -->
      <origin xyz="12 10.5 0.1" rpy="0 0 0"/>
      <geometry><box size="25 0.3 0.2"/></geometry>
      <material name="steel_grey"/>
    </visual>
    <visual><origin xyz="0 -0.5 -4" rpy="0 0 0"/><geometry><box size="0.4 0.4 8"/></geometry><material name="steel_grey"/></visual>
    <visual><origin xyz="24 -0.5 -4" rpy="0 0 0"/><geometry><box size="0.4 0.4 8"/></geometry><material name="steel_grey"/></visual>
    <visual><origin xyz="0 10.5 -4" rpy="0 0 0"/><geometry><box size="0.4 0.4 8"/></geometry><material name="steel_grey"/></visual>
    <visual><origin xyz="24 10.5 -4" rpy="0 0 0"/><geometry><box size="0.4 0.4 8"/></geometry><material name="steel_grey"/></visual>
  </link>

  <joint name="bridge" type="prismatic">
    <parent link="runway"/>
    <child link="girder"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.5" upper="23.5" effort="2e4" velocity="1.5"/>
  </joint>

  <link name="girder">
    <inertial>
      <origin xyz="0 5 0.45" rpy="0 0 0"/>
      <mass value="800.0"/>
      <inertia ixx="6700" ixy="0" ixz="0" iyy="30" iyz="0" izz="6700"/>
    </inertial>
    <visual>
      <origin xyz="0 5 0.45" rpy="0 0 0"/>
      <geometry><box size="0.5 11.4 0.5"/></geometry>
      <material name="crane_yellow"/>
    </visual>
  </link>

  <joint name="trolley" type="prismatic">
    <parent link="girder"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.5" upper="9.5" effort="5e3" velocity="1.0"/>
  </joint>

  <link name="carriage">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="50.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.9 0.7 0.2"/></geometry>
      <material name="trolley_orange"/>
    </visual>
  </link>

  <joint name="theta1" type="revolute">
    <parent link="carriage"/>
    <child link="rope_swing1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="5.0"/>
  </joint>

  <link name="rope_swing1"/>

  <joint name="theta2" type="revolute">
    <parent link="rope_swing1"/>
    <child link="rope_swing2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="5.0"/>
  </joint>

  <link name="rope_swing2"/>

  <joint name="hoist" type="prismatic">
    <parent link="rope_swing2"/>
    <child link="hook"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.3" upper="7.5" effort="1e4" velocity="1.0"/>
  </joint>

  <link name="hook">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="200.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.3"/></geometry>
      <material name="hook_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><box size="0.6 0.6 0.5"/></geometry>
      <material name="load_blue"/>
    </visual>
  </link>

  <transmission name="bridge_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="bridge"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="F_x"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="trolley_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="trolley"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="F_y"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="winch">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="hoist"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="M_w">
      <mechanicalReduction>10</mechanicalReduction>  <!-- 1 / r_w: the drum radius r_w = 0.1 m -->
      <rotorInertia>0.1</rotorInertia>                <!-- J_w [kg m^2] -->
    </actuator>
  </transmission>
</robot>
