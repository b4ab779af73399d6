<?xml version="1.0"?>
<robot name="arm5">
  <link name="base_link"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="50.000"/><inertia ixx="1.0000" ixy="0" ixz="0" iyy="1.0000" iyz="0" izz="1.0000"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="25.000"/><inertia ixx="0.5000" ixy="0" ixz="0" iyy="0.5000" iyz="0" izz="0.5000"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="16.667"/><inertia ixx="0.3333" ixy="0" ixz="0" iyy="0.3333" iyz="0" izz="0.3333"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="12.500"/><inertia ixx="0.2500" ixy="0" ixz="0" iyy="0.2500" iyz="0" izz="0.2500"/></inertial></link>
  <link name="l4"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="10.000"/><inertia ixx="0.2000" ixy="0" ixz="0" iyy="0.2000" iyz="0" izz="0.2000"/></inertial></link>
  <link name="l5"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="8.333"/><inertia ixx="0.1667" ixy="0" ixz="0" iyy="0.1667" iyz="0" izz="0.1667"/></inertial></link>
  <link name="flange"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="7.143"/><inertia ixx="0.1429" ixy="0" ixz="0" iyy="0.1429" iyz="0" izz="0.1429"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0.05 0 0.05" rpy="0 0 0"/><mass value="6.250"/><inertia ixx="0.1250" ixy="0" ixz="0" iyy="0.1250" iyz="0" izz="0.1250"/></inertial></link>
  <joint name="a1" type="revolute"><parent link="base_link"/><child link="l1"/><origin xyz="0.000000000 0.000000000 0.450000000" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="a2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.250000000 0.000000000 0.300000000" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.5" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="a3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.000000000 0.000000000 1.100000000" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="1.1" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="a4" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="1.200000000 0.000000000 0.120000000" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="a5" type="revolute"><parent link="l4"/><child link="l5"/><origin xyz="0.180000000 0.000000000 0.000000000" rpy="0.000000000 0.000000000 0.000000000"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="flange_joint" type="fixed"><parent link="l5"/><child link="flange"/><origin xyz="0.020000000 0.000000000 0.000000000" rpy="0.000000000 0.000000000 0.000000000"/>
  </joint>
  <joint name="tool_joint" type="fixed"><parent link="flange"/><child link="tool"/><origin xyz="0.150000000 0.030000000 -0.060000000" rpy="0.100000000 -0.200000000 0.050000000"/>
  </joint>
</robot>
