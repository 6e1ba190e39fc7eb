<?xml version="1.0"?>
<!-- The one-joint gripper of fig. 1 of Bicchi, "Analysis and Control of Power Grasping".
     Units: metres (a = 1 m). A revolute joint at the origin about +x carries the finger;
     contact c1 = (0, 0, 2a) lies on the finger, c2 and c3 on the palm's inclined jaw. -->
<robot name="fig1_gripper">
  <material name="palm_grey"><color rgba="0.55 0.57 0.6 1"/></material>
  <material name="finger_blue"><color rgba="0.25 0.45 0.8 1"/></material>

  <link name="palm">
    <visual>
      <origin xyz="0 1.1 -0.15"/>
      <geometry><box size="1.0 3.0 0.3"/></geometry>
      <material name="palm_grey"/>
    </visual>
    <!-- jaw face through c2 = (0, 2, 1), normal (0, -sqrt3/2, 1/2) -->
    <visual>
      <origin xyz="0 2.325 0.8125" rpy="0.5235987755982988 0 0"/>
      <geometry><box size="1.0 0.3 1.4"/></geometry>
      <material name="palm_grey"/>
    </visual>
    <!-- jaw face through c3 = (0, 2, 3), normal (0, -sqrt3/2, -1/2) -->
    <visual>
      <origin xyz="0 2.325 3.1875" rpy="-0.5235987755982988 0 0"/>
      <geometry><box size="1.0 0.3 1.4"/></geometry>
      <material name="palm_grey"/>
    </visual>
    <visual>
      <origin xyz="0 2.55 2.0"/>
      <geometry><box size="1.0 0.3 1.6"/></geometry>
      <material name="palm_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.15" length="1.1"/></geometry>
      <material name="palm_grey"/>
    </visual>
  </link>

  <joint name="finger_joint" type="revolute">
    <parent link="palm"/>
    <child link="finger"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="2"/>
  </joint>

  <!-- finger face at y = 0 carries c1 = (0, 0, 2), normal +y -->
  <link name="finger">
    <visual>
      <origin xyz="0 -0.15 1.25"/>
      <geometry><box size="0.8 0.3 2.5"/></geometry>
      <material name="finger_blue"/>
    </visual>
  </link>
</robot>
