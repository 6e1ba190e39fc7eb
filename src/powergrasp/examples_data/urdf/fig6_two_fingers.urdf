<?xml version="1.0"?>
<!-- The two three-joint fingers of fig. 6 of Bicchi, "Analysis and Control of Power Grasping".
     Units: centimetres (and N, N*cm). Each finger: a prismatic joint along -y, a revolute joint
     about +y through (0, y, 2) and one about +y through (2, y, 2); the first contact of each finger
     lies on its first link, the second on its last link. -->
<robot name="fig6_two_fingers">
  <material name="palm_grey"><color rgba="0.55 0.57 0.6 1"/></material>
  <material name="finger_blue"><color rgba="0.25 0.45 0.8 1"/></material>
  <material name="joint_dark"><color rgba="0.2 0.2 0.25 1"/></material>
  <link name="palm">
    <visual>
      <origin xyz="1.0 1.5 -0.25"/>
      <geometry><box size="3.5 4.5 0.5"/></geometry>
      <material name="palm_grey"/>
    </visual>
  </link>
  <!-- finger 1: prismatic along -y, then two revolute joints about +y -->
  <joint name="joint1" type="prismatic">
    <parent link="palm"/>
    <child link="f1_proximal"/>
    <origin xyz="0 0.0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.0" effort="50" velocity="1"/>
  </joint>
  <!-- proximal link: face x = 0 carries c1 = (0, 0, 1), normal +x -->
  <link name="f1_proximal">
    <visual>
      <origin xyz="-0.25 0 1.0"/>
      <geometry><box size="0.5 0.8 2.0"/></geometry>
      <material name="finger_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 2.0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.3" length="0.9"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="f1_proximal"/>
    <child link="f1_middle"/>
    <origin xyz="0 0 2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="1"/>
  </joint>
  <link name="f1_middle">
    <visual>
      <origin xyz="1.0 0 0.25"/>
      <geometry><box size="2.0 0.8 0.5"/></geometry>
      <material name="finger_blue"/>
    </visual>
    <visual>
      <origin xyz="2.0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.3" length="0.9"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="f1_middle"/>
    <child link="f1_distal"/>
    <origin xyz="2 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="1"/>
  </joint>
  <!-- distal link: face x = 2 carries c2 = (2, 0, 1), normal -x -->
  <link name="f1_distal">
    <visual>
      <origin xyz="0.25 0 -0.75"/>
      <geometry><box size="0.5 0.8 1.5"/></geometry>
      <material name="finger_blue"/>
    </visual>
  </link>
  <!-- finger 2: prismatic along -y, then two revolute joints about +y -->
  <joint name="joint4" type="prismatic">
    <parent link="palm"/>
    <child link="f2_proximal"/>
    <origin xyz="0 3.0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.0" effort="50" velocity="1"/>
  </joint>
  <!-- proximal link: face x = 0 carries c3 = (0, 3, 1), normal +x -->
  <link name="f2_proximal">
    <visual>
      <origin xyz="-0.25 0 1.0"/>
      <geometry><box size="0.5 0.8 2.0"/></geometry>
      <material name="finger_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 2.0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.3" length="0.9"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="f2_proximal"/>
    <child link="f2_middle"/>
    <origin xyz="0 0 2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="1"/>
  </joint>
  <link name="f2_middle">
    <visual>
      <origin xyz="1.0 0 0.25"/>
      <geometry><box size="2.0 0.8 0.5"/></geometry>
      <material name="finger_blue"/>
    </visual>
    <visual>
      <origin xyz="2.0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.3" length="0.9"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="f2_middle"/>
    <child link="f2_distal"/>
    <origin xyz="2 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="1"/>
  </joint>
  <!-- distal link: face x = 2 carries c4 = (2, 3, 1), normal -x -->
  <link name="f2_distal">
    <visual>
      <origin xyz="0.25 0 -0.75"/>
      <geometry><box size="0.5 0.8 1.5"/></geometry>
      <material name="finger_blue"/>
    </visual>
  </link>
</robot>
