# Fig. 6 of the paper, set up for `powergrasp simulate` (fig. 7, Newton law). Units: cm, N, N*cm, s.
# Same grasp as fig6.yaml. Try --delay 0.05 to see what a late load measurement does to the margins.
# Each finger touches the object with its first link (c1, c3) and its last link (c2, c4). K = I.
configuration: {joint1: 0.0, joint2: 0.0, joint3: 0.0, joint4: 0.0, joint5: 0.0, joint6: 0.0}
actuated: [joint1, joint2, joint3, joint4, joint5, joint6]
object: {origin: [0, 0, 0], shape: box, size: [2, 4, 1.2], pose: [1, 1.5, 1, 0, 0, 0]}   # the box between the fingers (drawing only)
defaults: {mu: 0.7, f_min: 0.1, f_max: 10.0, stiffness: 1.0}
contacts:
  - {name: c1, link: f1_proximal, frame: world, point: [0, 0, 1], normal: [1, 0, 0]}
  - {name: c2, link: f1_distal,   frame: world, point: [2, 0, 1], normal: [-1, 0, 0]}
  - {name: c3, link: f2_proximal, frame: world, point: [0, 3, 1], normal: [1, 0, 0]}
  - {name: c4, link: f2_distal,   frame: world, point: [2, 3, 1], normal: [-1, 0, 0]}
load:            # 1 N along +z at d = (1, 1.5, 1) cm: w = (0, 0, 1, 1.5, -1, 0)
  force: [0, 0, 1]
  at: [1, 1.5, 1]
history:         # the load doubles at t = 0.5 s, then a slow sinusoidal moment about x
  - {kind: step, time: 0.5, force: [0, 0, 1], at: [1, 1.5, 1]}
  - {kind: sine, start: 1.0, period: 1.0, moment: [0.5, 0, 0]}
controller:
  method: newton     # eq. (34)
  zeta: 20           # [1/s]
  dt: 0.01
  duration: 2.0
  y0: auto
  compensation: servo
