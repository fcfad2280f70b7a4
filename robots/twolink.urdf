<?xml version="1.0"?>
<!--
twolink: the paper's 2-link planar arm, parameter Set A of docs/paper-notes.md §3 (uniform rods).
  m1 = m2 = 1 kg, l1 = l2 = 1 m, lc1 = lc2 = 0.5 m, I1 = I2 = m l^2 / 12 = 1/12 kg m^2 (about the COM), g = 9.81 m/s^2.
The arm moves in the vertical x-z plane; joint1's frame is rolled +90 deg about x so that both joint axes
(local z) are world -y, so q = 0 points the link along +x
(horizontal) and q > 0 lifts it against gravity (-z), as in docs/paper-notes.md §3:
  G = [(m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1+q2), m2 lc2 g cos(q1+q2)].
Inertia about the joint axis is izz (iyy equal, ixx = 1e-4 kg m^2 keeps the tensor positive definite).
-->
<robot name="twolink">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1000" velocity="10"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="1000" velocity="10"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
