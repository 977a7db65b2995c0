<?xml version="1.0"?>
<!--
  arm_hand: a 7-DoF arm with a three-finger hand, written for torchsym (MIT licence, no meshes).

  Kinematic structure: iiwa / Schunk-LWA-like alternating roll (z) and pitch (x) joints on a
  pedestal beside the table, followed by an SDH-like hand: two fingers on a shared knuckle
  rotation (finger2_knuckle mimics finger1_knuckle with multiplier -1), a fixed thumb (finger3),
  and a proximal and a distal flexion joint per finger (1 + 6 = 7 independent hand joints).

  World frame: metres, z up, table top z = 0 centred at the origin, 1.2 x 0.8 m.
  The pedestal stands at the middle of the long side y = -0.4, at (0, -0.55, 0); its top, the
  first joint, is 0.15 m above the table top. At the zero configuration the arm points straight
  up; positive pitch angles lean it towards +y (the table).

  Lengths: pedestal 0.15, shoulder (arm_joint_2) 0.17 above arm_joint_1, upper arm 0.45
  (arm_joint_2 to arm_joint_4), forearm 0.45 (arm_joint_4 to the wrist centre arm_joint_6),
  wrist centre to flange 0.10: 1.00 m from the shoulder to the flange. Palm 0.08; finger
  segments 0.0865 (proximal) and 0.0685 (distal, including the fingertip sphere).

  Every link carries the same primitives (cylinder, sphere) as visual and collision geometry.
  The links *_tip (fixed) sit at the centre of each fingertip sphere; the link palm is the
  centre of the palm face, its z axis the approach direction.
-->
<robot name="arm_hand">
  <material name="pedestal"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="arm"><color rgba="0.95 0.55 0.1 1"/></material>
  <material name="joint"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="hand"><color rgba="0.2 0.2 0.25 1"/></material>
  <material name="tip"><color rgba="0.1 0.4 0.8 1"/></material>
  <link name="world"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 -0.55 0" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="2.7800e-02" ixy="0" ixz="0" iyy="2.7800e-02" iyz="0" izz="2.5600e-02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.15"/></geometry>
      <material name="pedestal"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="arm_link1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="176" velocity="1.7"/>
  </joint>
  <link name="arm_link1">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="1.4533e-02" ixy="0" ixz="0" iyy="1.4533e-02" iyz="0" izz="9.8000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.17"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link1"/>
    <child link="arm_link2"/>
    <origin xyz="0 0 0.17" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.09" upper="2.09" effort="176" velocity="1.7"/>
  </joint>
  <link name="arm_link2">
    <inertial>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="2.1100e-02" ixy="0" ixz="0" iyy="2.1100e-02" iyz="0" izz="8.4500e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
      <material name="joint"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.225"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.225"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link2"/>
    <child link="arm_link3"/>
    <origin xyz="0 0 0.225" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="110" velocity="1.75"/>
  </joint>
  <link name="arm_link3">
    <inertial>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="1.5825e-02" ixy="0" ixz="0" iyy="1.5825e-02" iyz="0" izz="6.3375e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.225"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.225"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link3"/>
    <child link="arm_link4"/>
    <origin xyz="0 0 0.225" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.35" upper="2.35" effort="110" velocity="2.25"/>
  </joint>
  <link name="arm_link4">
    <inertial>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="1.3821e-02" ixy="0" ixz="0" iyy="1.3821e-02" iyz="0" izz="4.8600e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="joint"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.225"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.225"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link4"/>
    <child link="arm_link5"/>
    <origin xyz="0 0 0.225" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" effort="40" velocity="2.4"/>
  </joint>
  <link name="arm_link5">
    <inertial>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="8.7019e-03" ixy="0" ixz="0" iyy="8.7019e-03" iyz="0" izz="3.0600e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.225"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.225"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_6" type="revolute">
    <parent link="arm_link5"/>
    <child link="arm_link6"/>
    <origin xyz="0 0 0.225" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.09" upper="2.09" effort="40" velocity="3.1"/>
  </joint>
  <link name="arm_link6">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="1.9012e-03" ixy="0" ixz="0" iyy="1.9012e-03" iyz="0" izz="2.7225e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="joint"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.06"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="arm_joint_7" type="revolute">
    <parent link="arm_link6"/>
    <child link="arm_link7"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="40" velocity="3.1"/>
  </joint>
  <link name="arm_link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="2.2750e-04" ixy="0" ixz="0" iyy="2.2750e-04" iyz="0" izz="3.7500e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="flange_to_palm" type="fixed">
    <parent link="arm_link7"/>
    <child link="palm"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="palm">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1.1583e-03" ixy="0" ixz="0" iyy="1.1583e-03" iyz="0" izz="1.2500e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="finger1_knuckle" type="revolute">
    <parent link="palm"/>
    <child link="finger1_knuckle"/>
    <origin xyz="0.019 0.0329 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5708" effort="5" velocity="1"/>
  </joint>
  <link name="finger1_knuckle">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="5.7167e-06" ixy="0" ixz="0" iyy="5.7167e-06" iyz="0" izz="8.1000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
    </collision>
  </link>
  <joint name="finger1_proximal" type="revolute">
    <parent link="finger1_knuckle"/>
    <child link="finger1_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="1.5"/>
  </joint>
  <link name="finger1_proximal">
    <inertial>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.8752e-05" ixy="0" ixz="0" iyy="6.8752e-05" iyz="0" izz="1.2800e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
    </collision>
  </link>
  <joint name="finger1_distal" type="revolute">
    <parent link="finger1_proximal"/>
    <child link="finger1_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="3" velocity="1.5"/>
  </joint>
  <link name="finger1_distal">
    <inertial>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.3722e-05" ixy="0" ixz="0" iyy="2.3722e-05" iyz="0" izz="7.8400e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
    </collision>
  </link>
  <joint name="finger1_tip_joint" type="fixed">
    <parent link="finger1_distal"/>
    <child link="finger1_tip"/>
    <origin xyz="0 0 0.0545" rpy="0 0 0"/>
  </joint>
  <link name="finger1_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8400e-07" ixy="0" ixz="0" iyy="7.8400e-07" iyz="0" izz="7.8400e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
    </collision>
  </link>
  <joint name="finger2_knuckle" type="revolute">
    <parent link="palm"/>
    <child link="finger2_knuckle"/>
    <origin xyz="0.019 -0.0329 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="0" effort="5" velocity="1"/>
    <mimic joint="finger1_knuckle" multiplier="-1" offset="0"/>
  </joint>
  <link name="finger2_knuckle">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="5.7167e-06" ixy="0" ixz="0" iyy="5.7167e-06" iyz="0" izz="8.1000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
    </collision>
  </link>
  <joint name="finger2_proximal" type="revolute">
    <parent link="finger2_knuckle"/>
    <child link="finger2_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="1.5"/>
  </joint>
  <link name="finger2_proximal">
    <inertial>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.8752e-05" ixy="0" ixz="0" iyy="6.8752e-05" iyz="0" izz="1.2800e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
    </collision>
  </link>
  <joint name="finger2_distal" type="revolute">
    <parent link="finger2_proximal"/>
    <child link="finger2_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="3" velocity="1.5"/>
  </joint>
  <link name="finger2_distal">
    <inertial>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.3722e-05" ixy="0" ixz="0" iyy="2.3722e-05" iyz="0" izz="7.8400e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
    </collision>
  </link>
  <joint name="finger2_tip_joint" type="fixed">
    <parent link="finger2_distal"/>
    <child link="finger2_tip"/>
    <origin xyz="0 0 0.0545" rpy="0 0 0"/>
  </joint>
  <link name="finger2_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8400e-07" ixy="0" ixz="0" iyy="7.8400e-07" iyz="0" izz="7.8400e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
    </collision>
  </link>
  <joint name="finger3_base" type="fixed">
    <parent link="palm"/>
    <child link="finger3_knuckle"/>
    <origin xyz="-0.038 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger3_knuckle">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="5.7167e-06" ixy="0" ixz="0" iyy="5.7167e-06" iyz="0" izz="8.1000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.02"/></geometry>
    </collision>
  </link>
  <joint name="finger3_proximal" type="revolute">
    <parent link="finger3_knuckle"/>
    <child link="finger3_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="1.5"/>
  </joint>
  <link name="finger3_proximal">
    <inertial>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="6.8752e-05" ixy="0" ixz="0" iyy="6.8752e-05" iyz="0" izz="1.2800e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.0865"/></geometry>
    </collision>
  </link>
  <joint name="finger3_distal" type="revolute">
    <parent link="finger3_proximal"/>
    <child link="finger3_distal"/>
    <origin xyz="0 0 0.0865" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="3" velocity="1.5"/>
  </joint>
  <link name="finger3_distal">
    <inertial>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.3722e-05" ixy="0" ixz="0" iyy="2.3722e-05" iyz="0" izz="7.8400e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.014" length="0.0545"/></geometry>
    </collision>
  </link>
  <joint name="finger3_tip_joint" type="fixed">
    <parent link="finger3_distal"/>
    <child link="finger3_tip"/>
    <origin xyz="0 0 0.0545" rpy="0 0 0"/>
  </joint>
  <link name="finger3_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="7.8400e-07" ixy="0" ixz="0" iyy="7.8400e-07" iyz="0" izz="7.8400e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.014"/></geometry>
    </collision>
  </link>
</robot>
