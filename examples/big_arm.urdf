<?xml version="1.0"?>
<!-- The book's three-joint arm (robots/arm3.urdf) scaled by 2.5: segments 0.325, 0.775, 0.825 length units. An example for examples/big_arm.toml. -->
<robot name="big_arm">
  <material name="base"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="joint"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="link_a"><color rgba="0.93 0.55 0.15 1"/></material>
  <material name="link_b"><color rgba="0.20 0.50 0.85 1"/></material>
  <material name="tool"><color rgba="0.85 0.15 0.20 1"/></material>
  <link name="base_link">
    <visual name="base_plate">
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.15" length="0.05"/></geometry>
      <material name="base"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="10" velocity="3"/>
  </joint>
  <link name="link1">
    <visual name="link1_segment">
      <origin xyz="0 0 0.1625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.325"/></geometry>
      <material name="link_a"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.325" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7" upper="1.9" effort="10" velocity="3"/>
  </joint>
  <link name="link2">
    <visual name="link2_joint">
      <geometry><sphere radius="0.0675"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link2_segment">
      <origin xyz="0 0 0.3875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.775"/></geometry>
      <material name="link_b"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.775" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="3.0" effort="10" velocity="3"/>
  </joint>
  <link name="link3">
    <visual name="link3_joint">
      <geometry><sphere radius="0.0675"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link3_segment">
      <origin xyz="0 0 0.4125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.825"/></geometry>
      <material name="link_a"/>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0.825" rpy="0 0 0"/>
  </joint>
  <link name="end_effector">
    <visual name="tool_tip">
      <geometry><sphere radius="0.055"/></geometry>
      <material name="tool"/>
    </visual>
  </link>
</robot>
