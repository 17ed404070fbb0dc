<?xml version="1.0"?>
<!-- Five-joint (redundant) arm of Ritter, Martinetz & Schulten (1992), Fig. 11.8. joint1 turns about the vertical axis; joints 2-5 have parallel horizontal axes. At zero angles the arm points straight up. Lengths in length units. -->
<robot name="arm5">
  <material name="base"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="joint"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="link_a"><color rgba="0.93 0.55 0.15 1"/></material>
  <material name="link_b"><color rgba="0.20 0.50 0.85 1"/></material>
  <material name="tool"><color rgba="0.85 0.15 0.20 1"/></material>
  <link name="base_link">
    <visual name="base_plate">
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.02"/></geometry>
      <material name="base"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="10" velocity="3"/>
  </joint>
  <link name="link1">
    <visual name="link1_segment">
      <origin xyz="0 0 0.0650" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.1300"/></geometry>
      <material name="link_a"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.1300" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7" upper="1.9" effort="10" velocity="3"/>
  </joint>
  <link name="link2">
    <visual name="link2_joint">
      <geometry><sphere radius="0.027"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link2_segment">
      <origin xyz="0 0 0.0950" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.1900"/></geometry>
      <material name="link_b"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.1900" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="10" velocity="3"/>
  </joint>
  <link name="link3">
    <visual name="link3_joint">
      <geometry><sphere radius="0.027"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link3_segment">
      <origin xyz="0 0 0.0950" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.1900"/></geometry>
      <material name="link_a"/>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.1900" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="10" velocity="3"/>
  </joint>
  <link name="link4">
    <visual name="link4_joint">
      <geometry><sphere radius="0.027"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link4_segment">
      <origin xyz="0 0 0.0950" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.1900"/></geometry>
      <material name="link_b"/>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.1900" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="10" velocity="3"/>
  </joint>
  <link name="link5">
    <visual name="link5_joint">
      <geometry><sphere radius="0.027"/></geometry>
      <material name="joint"/>
    </visual>
    <visual name="link5_segment">
      <origin xyz="0 0 0.0750" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.1500"/></geometry>
      <material name="link_a"/>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link5"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0.1500" rpy="0 0 0"/>
  </joint>
  <link name="end_effector">
    <visual name="tool_tip">
      <geometry><sphere radius="0.022"/></geometry>
      <material name="tool"/>
    </visual>
  </link>
</robot>
