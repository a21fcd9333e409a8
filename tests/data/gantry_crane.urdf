<?xml version="1.0"?>
<!-- A second model for the generic servo solver: an overhead (gantry) crane with a bridge
     travelling along x, a trolley along y, the same two swing joints and hoist as the rotary
     crane, and a 3 kg hook frame between the swing joints and the load (a different tree). -->
<robot name="gantry_crane">
  <link name="rails"/>
  <joint name="x" type="prismatic">
    <parent link="rails"/><child link="bridge"/>
    <axis xyz="1 0 0"/><limit lower="-20" upper="20" effort="1e4" velocity="2"/>
  </joint>
  <link name="bridge">
    <inertial><mass value="200"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="y" type="prismatic">
    <parent link="bridge"/><child link="trolley"/>
    <axis xyz="0 1 0"/><limit lower="-20" upper="20" effort="1e4" velocity="2"/>
  </joint>
  <link name="trolley">
    <inertial><mass value="20"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="theta1" type="revolute">
    <parent link="trolley"/><child link="swing1"/>
    <axis xyz="-1 0 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="5"/>
  </joint>
  <link name="swing1"/>
  <joint name="theta2" type="revolute">
    <parent link="swing1"/><child link="swing2"/>
    <axis xyz="0 -1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="5"/>
  </joint>
  <link name="swing2"/>
  <joint name="l" type="prismatic">
    <parent link="swing2"/><child link="hook"/>
    <axis xyz="0 0 -1"/><limit lower="0.3" upper="15" effort="1e4" velocity="2"/>
  </joint>
  <link name="hook">
    <inertial><mass value="50"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="hook_to_load" type="fixed">
    <parent link="hook"/><child link="payload"/>
  </joint>
  <link name="payload">
    <inertial><mass value="150"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
</robot>
