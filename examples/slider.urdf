<?xml version="1.0"?>
<!-- A telescoping arm: a turning column on an offset, turned base, a shoulder, and a prismatic
     ram (0 to 0.25 long). Its reach is a thick shell round the shoulder, with a hole in the middle,
     so the book's box does not fit it; examples/slider.toml lets vmc place the scene itself. -->
<robot name="slider">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="pedestal"/>
    <origin xyz="0.05 -0.04 0.03" rpy="0 0 0.2"/>
  </joint>
  <link name="pedestal"><visual><geometry><cylinder radius="0.04" length="0.02"/></geometry></visual></link>
  <joint name="turn" type="revolute">
    <parent link="pedestal"/><child link="column"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="1" velocity="1"/>
  </joint>
  <link name="column"/>
  <joint name="shoulder" type="revolute">
    <parent link="column"/><child link="boom"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.6" effort="1" velocity="1"/>
  </joint>
  <link name="boom"/>
  <joint name="slide" type="prismatic">
    <parent link="boom"/><child link="ram"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1" velocity="1"/>
  </joint>
  <link name="ram"/>
  <joint name="tool_mount" type="fixed">
    <parent link="ram"/><child link="tool"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
