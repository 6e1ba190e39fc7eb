# Allegro right hand (example-robot-data) in a power grasp of a cylinder (axis along y through
# (0.055, y, 0.02), radius about 0.044) held against the palm. Units: m, N.
# Palm and proximal-phalanx contacts are given in link frames (front face +x of the palm, inner +x face
# of the phalanx); fingertip contacts in world frame, on the tip spheres (radius 0.012) facing the
# cylinder's axis. Used by the viewer tests (tests/test_view_*.py).
configuration:
  joint_0.0: 0.0
  joint_1.0: 0.7
  joint_2.0: 0.8
  joint_3.0: 0.6
  joint_4.0: 0.0
  joint_5.0: 0.7
  joint_6.0: 0.8
  joint_7.0: 0.6
  joint_8.0: 0.0
  joint_9.0: 0.7
  joint_10.0: 0.8
  joint_11.0: 0.6
  joint_12.0: 1.2
  joint_13.0: 0.6
  joint_14.0: 0.6
  joint_15.0: 0.6
object: {origin: [0.055, 0.0, 0.02]}
defaults: {mu: 0.6, f_min: 0.1, f_max: 10.0, stiffness: 1000.0}
contacts:
  - {name: palm,       link: palm_link,     point: [0.0111, 0.0, -0.02], normal: [1, 0.0, 0.0]}
  - {name: index_pp,   link: link_1.0,      point: [0.0098, 0.0, 0.027], normal: [1, 0.0, 0.0]}
  - {name: middle_pp,  link: link_5.0,      point: [0.0098, 0.0, 0.027], normal: [1, 0.0, 0.0]}
  - {name: index_tip,  link: link_3.0_tip,  frame: world, point: [0.0859, 0.0476, 0.0389], normal: [-0.852584006, 0.0, -0.522590196]}
  - {name: middle_tip, link: link_7.0_tip,  frame: world, point: [0.0862, 0.0, 0.0409], normal: [-0.830060449, 0.0, -0.557673427]}
  - {name: ring_tip,   link: link_11.0_tip, frame: world, point: [0.0859, -0.0476, 0.0389], normal: [-0.852584006, 0.0, -0.522590196]}
  - {name: thumb_tip,  link: link_15.0_tip, frame: world, point: [0.0954, 0.0230, -0.0096], normal: [-0.806811747, 0.0, 0.590808602]}
load:            # 2 N of weight along -z at the cylinder's centre
  force: [0, 0, -2.0]
  at: [0.055, 0.0, 0.02]
