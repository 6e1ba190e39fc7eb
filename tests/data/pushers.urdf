<?xml version="1.0"?>
<robot name="pushers">
  <!-- Four prismatic pushers in opposed pairs (a1/b1 at y = 0, a2/b2 at y = 1), pushing along x toward
       x = 0. A box face of each pusher (0.2 m cube) sits at x = -1 / +1. Contacts at (-1, y, 0) / (1, y, 0).
       By hand (K = I): g = 6, h = rank D - dim(R(D) & R(G^T)) = 4 - 1 = 3. -->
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
