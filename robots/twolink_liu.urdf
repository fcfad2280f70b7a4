<?xml version="1.0"?>
<!--
twolink_liu: the 2-link arm of J. Liu's sliding-mode textbook, parameter Set B of docs/paper-notes.md §3.
  p = [2.9, 0.76, 0.87, 3.04, 0.87] with g = 9.8 m/s^2, reproduced by
  l1 = 1 m, m1 = 2.6 kg, lc1 = 0.5 m, I1 = 0.51 kg m^2; l2 = 1 m, m2 = 1.74 kg, lc2 = 0.5 m, I2 = 0.325 kg m^2.
  (p1 = I1 + m1 lc1^2 + m2 l1^2, p2 = I2 + m2 lc2^2, p3 = m2 l1 lc2, p4 = m1 lc1 + m2 l1, p5 = m2 lc2.)
  The registry loads it with g = 9.8 m/s^2.
The arm moves in the vertical x-z plane; joint1's frame is rolled +90 deg about x so that both joint axes
(local z) are world -y, so q = 0 points the link along +x
(horizontal) and q > 0 lifts it against gravity (-z), as in docs/paper-notes.md §3:
  G = [(m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1+q2), m2 lc2 g cos(q1+q2)].
Inertia about the joint axis is izz (iyy equal, ixx = 1e-4 kg m^2 keeps the tensor positive definite).
-->
<robot name="twolink_liu">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>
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
      <mass value="1.74"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.325" iyz="0" izz="0.325"/>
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
