<?xml version="1.0"?>
<robot name="arm_pushers">
  <!-- A two-joint arm carrying the pusher hand: root: palm fixes shoulder and elbow. -->
  <link name="base"/>
  <link name="upper"><visual><geometry><cylinder radius="0.05" length="1"/></geometry></visual></link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <link name="forearm"/>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="forearm"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
  <joint name="wrist_fixed" type="fixed">
    <parent link="forearm"/><child link="palm"/><origin xyz="2 0 0.5" rpy="0.3 0 0"/>
  </joint>
  <link name="palm">
    <collision><origin xyz="0 0.5 -0.6"/><geometry><box size="2.0 2.0 0.2"/></geometry></collision>
  </link>
  <link name="a1">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="a1_joint" type="prismatic">
    <parent link="palm"/><child link="a1"/>
    <origin xyz="-1.1 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
  </joint>
  <link name="b1">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="b1_joint" type="prismatic">
    <parent link="palm"/><child link="b1"/>
    <origin xyz="1.1 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
  </joint>
  <link name="a2">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="a2_joint" type="prismatic">
    <parent link="palm"/><child link="a2"/>
    <origin xyz="-1.1 1 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
  </joint>
  <link name="b2">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="b2_joint" type="prismatic">
    <parent link="palm"/><child link="b2"/>
    <origin xyz="1.1 1 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
  </joint>
</robot>
