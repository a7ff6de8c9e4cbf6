<?xml version="1.0"?>
<!-- Two-link arm in a vertical plane (Feng, Yu & Man 2002; Neila & Tarak 2011): point
     masses m1 = 0.5 kg and m2 = 1.5 kg at the tips of links r1 = 1 m and r2 = 0.8 m, no
     link inertia about the centres of mass. Angles are from the horizontal x axis, turning
     up (axis -y); the shoulder sits 2 m above the floor on a post so the arm swings clear of
     it. The rotor inertias J1 = J2 = 5 kg m^2 and the disturbance are in planar2.toml.
     The visuals are URDF primitives: a post, two bars, the joints and the point masses.
     docs/robots.md gives the closed form and the torque rating's reasoning. -->
<robot name="planar2">
  <material name="post_grey"><color rgba="0.45 0.46 0.48 1.0"/></material>
  <material name="bar_blue"><color rgba="0.22 0.42 0.69 1.0"/></material>
  <material name="bar_orange"><color rgba="0.90 0.50 0.13 1.0"/></material>
  <material name="joint_grey"><color rgba="0.26 0.26 0.28 1.0"/></material>
  <material name="mass_steel"><color rgba="0.62 0.63 0.66 1.0"/></material>

  <link name="base_link">
    <visual name="post">
      <origin xyz="0 0.09 0.97" rpy="0 0 0"/>
      <geometry><box size="0.12 0.06 1.94"/></geometry>
      <material name="post_grey"/>
    </visual>
    <visual name="foot">
      <origin xyz="0 0.09 0.01" rpy="0 0 0"/>
      <geometry><box size="0.5 0.3 0.02"/></geometry>
      <material name="post_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 2.0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="10.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual name="link1_bar">
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.05 0.06"/></geometry>
      <material name="bar_blue"/>
    </visual>
    <visual name="joint1_hub">
      <origin xyz="0 0.02 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <visual name="mass1">
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="mass_steel"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="70.0" velocity="10.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual name="link2_bar">
      <origin xyz="0.4 -0.07 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.05 0.06"/></geometry>
      <material name="bar_orange"/>
    </visual>
    <visual name="joint2_hub">
      <origin xyz="0 -0.035 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <visual name="mass2">
      <origin xyz="0.8 -0.07 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="mass_steel"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
