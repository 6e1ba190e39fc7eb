<!-- Fig. 6 of Bicchi, "Analysis and Control of Power Grasping", as MJCF: the same two three-joint fingers as
     urdf/fig6_two_fingers.urdf (units: cm). Each finger: a slide joint along -y, a hinge about +y through
     (0, y, 2) and one about +y through (2, y, 2). Bodies are named as the URDF's links, joints as its joints. -->
<mujoco model="fig6_two_fingers">
  <compiler angle="radian"/>
  <worldbody>
    <body name="palm" pos="0 0 0">
      <geom type="box" pos="1.0 1.5 -0.25" size="1.75 2.25 0.25"/>
      <body name="f1_proximal" pos="0 0 0">
        <joint name="joint1" type="slide" axis="0 -1 0" limited="true" range="-1 1"/>
        <geom type="box" pos="-0.25 0 1.0" size="0.25 0.4 1.0"/>
        <body name="f1_middle" pos="0 0 2">
          <joint name="joint2" type="hinge" axis="0 1 0" limited="true" range="-1.5 1.5"/>
          <geom type="box" pos="1.0 0 0.25" size="1.0 0.4 0.25"/>
          <body name="f1_distal" pos="2 0 0">
            <joint name="joint3" type="hinge" axis="0 1 0" limited="true" range="-1.5 1.5"/>
            <geom type="box" pos="0.25 0 -0.75" size="0.25 0.4 0.75"/>
          </body>
        </body>
      </body>
      <body name="f2_proximal" pos="0 3 0">
        <joint name="joint4" type="slide" axis="0 -1 0" limited="true" range="-1 1"/>
        <geom type="box" pos="-0.25 0 1.0" size="0.25 0.4 1.0"/>
        <body name="f2_middle" pos="0 0 2">
          <joint name="joint5" type="hinge" axis="0 1 0" limited="true" range="-1.5 1.5"/>
          <geom type="box" pos="1.0 0 0.25" size="1.0 0.4 0.25"/>
          <body name="f2_distal" pos="2 0 0">
            <joint name="joint6" type="hinge" axis="0 1 0" limited="true" range="-1.5 1.5"/>
            <geom type="box" pos="0.25 0 -0.75" size="0.25 0.4 0.75"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
