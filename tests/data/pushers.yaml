# Contacts of the pusher hand (tests/data/pushers.urdf), link frames: each pusher's face toward x = 0.
contacts:
  - {name: a1, link: a1, point: [0.1, 0, 0], normal: [1, 0, 0]}
  - {name: b1, link: b1, point: [-0.1, 0, 0], normal: [-1, 0, 0]}
  - {name: a2, link: a2, point: [0.1, 0, 0], normal: [1, 0, 0]}
  - {name: b2, link: b2, point: [-0.1, 0, 0], normal: [-1, 0, 0]}
