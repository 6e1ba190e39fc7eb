<?xml version="1.0"?>
<!-- continuous, prismatic and fixed joints, for the finite-difference test of D -->
<robot name="core_chain">
  <link name="base"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="l1"/>
  <joint name="slide" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.5 0" rpy="0 0.4 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="l2"/>
  <joint name="weld" type="fixed">
    <parent link="l2"/><child link="tip"/>
    <origin xyz="0.2 0.1 0.3" rpy="0 0 0.7"/>
  </joint>
  <link name="tip"/>
  <joint name="bend" type="revolute">
    <parent link="tip"/><child link="l3"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <link name="l3"/>
</robot>
