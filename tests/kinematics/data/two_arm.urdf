<?xml version="1.0"?>
<!-- A second, small robot for the tests of kinematics.robot (written for torchsym, MIT):
     a 3-DoF arm (continuous yaw, two pitches) with a two-finger gripper (2 DoF). The root link
     carries geometry (no world frame); origins use rpy and boxes to exercise the general paths. -->
<robot name="two_arm">
  <link name="pedestal">
    <inertial><mass value="3"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0.3"/><geometry><box size="0.16 0.12 0.1"/></geometry></collision>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0.3"/><geometry><box size="0.16 0.12 0.1"/></geometry></visual>
  </link>
  <joint name="yaw" type="continuous">
    <parent link="pedestal"/><child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit effort="20" velocity="2"/>
  </joint>
  <link name="turret">
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.05" length="0.08"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper"/>
    <origin xyz="0 0 0.08" rpy="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="20" velocity="2"/>
  </joint>
  <link name="upper">
    <collision><origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/><geometry><box size="0.04 0.05 0.3"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/>
  </joint>
  <link name="fore">
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
    <collision><origin xyz="0.12 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <joint name="wrist" type="fixed">
    <parent link="fore"/><child link="gripper"/>
    <origin xyz="0.24 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="gripper">
    <collision><origin xyz="0 0 0.01"/><geometry><box size="0.03 0.1 0.02"/></geometry></collision>
  </link>
  <joint name="left_finger_joint" type="revolute">
    <parent link="gripper"/><child link="left_finger"/>
    <origin xyz="0 0.04 0.02"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.6" effort="2" velocity="1"/>
  </joint>
  <link name="left_finger">
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.02 0.01 0.06"/></geometry></collision>
  </link>
  <joint name="left_tip_joint" type="fixed">
    <parent link="left_finger"/><child link="left_tip"/><origin xyz="0 0 0.06"/>
  </joint>
  <link name="left_tip"/>
  <joint name="right_finger_joint" type="revolute">
    <parent link="gripper"/><child link="right_finger"/>
    <origin xyz="0 -0.04 0.02"/><axis xyz="-1 0 0"/>
    <limit lower="-0.2" upper="0.6" effort="2" velocity="1"/>
  </joint>
  <link name="right_finger">
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.02 0.01 0.06"/></geometry></collision>
  </link>
  <joint name="right_tip_joint" type="fixed">
    <parent link="right_finger"/><child link="right_tip"/><origin xyz="0 0 0.06"/>
  </joint>
  <link name="right_tip"/>
</robot>
