<?xml version="1.0"?>
<!-- A user's own overhead crane, as someone would write it without knowing crane_sim: its own joint
     and link names, its masses only here (a 250 kg hook load), no transmissions (the scenario maps
     the inputs), a cab fixed to the girder off its centre, damped rail drives, and swing joints in
     the other order (along the girder first). The bridge travels along x, the cart along y. -->
<robot name="my_gantry">
  <link name="runway"/>
  <joint name="bridge" type="prismatic">
    <parent link="runway"/><child link="girder"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.5" upper="30" effort="2e4" velocity="1.5"/>
    <dynamics damping="50"/>
  </joint>
  <link name="girder">
    <inertial><origin xyz="0 6 0"/><mass value="1200"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="cab_mount" type="fixed">
    <parent link="girder"/><child link="cab"/>
    <origin xyz="0 -1 0.5"/>
  </joint>
  <link name="cab">
    <inertial><mass value="300"/><inertia ixx="10" ixy="0" ixz="0" iyy="10" iyz="0" izz="10"/></inertial>
  </link>
  <joint name="cart" type="prismatic">
    <parent link="girder"/><child link="trolley"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.5" upper="12" effort="1e4" velocity="1"/>
    <dynamics damping="20"/>
  </joint>
  <link name="trolley">
    <inertial><mass value="80"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="sway_along" type="revolute">
    <parent link="trolley"/><child link="sway1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="4"/>
  </joint>
  <link name="sway1"/>
  <joint name="sway_across" type="revolute">
    <parent link="sway1"/><child link="sway2"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="4"/>
  </joint>
  <link name="sway2"/>
  <joint name="hoist" type="prismatic">
    <parent link="sway2"/><child link="hook"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.5" upper="7.5" effort="2e4" velocity="1"/>
  </joint>
  <link name="hook">
    <inertial><mass value="250"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
</robot>
