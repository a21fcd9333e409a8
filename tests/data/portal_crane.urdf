<?xml version="1.0"?>
<!-- A portal crane on a quay, as its owner would write it: the portal travels on rails along x, the
     jib slews about z on top of it and the rope hangs from the jib head 8 m out (no trolley), so
     the carriers are a prismatic joint, then a revolute one. A 3 t spreader, no transmissions. -->
<robot name="portal_d">
  <link name="quay"><visual><origin xyz="15 0 -0.1"/><geometry><box size="40 20 0.2"/></geometry></visual></link>
  <joint name="gantry_travel" type="prismatic">
    <parent link="quay"/><child link="portal"/>
    <origin xyz="0 0 10"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="30" effort="5e4" velocity="0.6"/>
  </joint>
  <link name="portal">
    <inertial><origin xyz="0 0 -5"/><mass value="8000"/><inertia ixx="1e4" ixy="0" ixz="0" iyy="1e4" iyz="0" izz="1e4"/></inertial>
    <visual><origin xyz="0 0 -5"/><geometry><box size="3 3 10"/></geometry></visual>
  </link>
  <joint name="slewing" type="revolute">
    <parent link="portal"/><child link="jib"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.2" upper="3.2" effort="2e5" velocity="0.3"/>
  </joint>
  <link name="jib">
    <inertial><origin xyz="3 0 0"/><mass value="2000"/><inertia ixx="100" ixy="0" ixz="0" iyy="9000" iyz="0" izz="9000"/></inertial>
    <visual><origin xyz="4 0 0"/><geometry><box size="9 0.5 0.5"/></geometry></visual>
  </link>
  <joint name="jib_head" type="fixed">
    <parent link="jib"/><child link="head"/>
    <origin xyz="8 0 0"/>
  </joint>
  <link name="head"/>
  <joint name="sway1" type="revolute">
    <parent link="head"/><child link="a1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.7" upper="0.7" effort="0" velocity="3"/>
  </joint>
  <link name="a1"/>
  <joint name="sway2" type="revolute">
    <parent link="a1"/><child link="a2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.7" effort="0" velocity="3"/>
  </joint>
  <link name="a2"/>
  <joint name="hoist" type="prismatic">
    <parent link="a2"/><child link="spreader"/>
    <axis xyz="0 0 -1"/>
    <limit lower="1" upper="9.5" effort="1e5" velocity="0.8"/>
  </joint>
  <link name="spreader"><inertial><mass value="3000"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>
