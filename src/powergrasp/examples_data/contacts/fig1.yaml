# Fig. 1 of the paper: the one-joint gripper, a = 1 m. Units: m, N, N*m.
# c1 lies on the finger, c2 and c3 on the palm. K = diag(100k ... ) with K(2,2) = k, k = 1 N/m.
configuration: {finger_joint: 0.0}
object: {origin: [0, 0, 0]}
defaults: {mu: 0.7, f_min: 0.1, f_max: 10.0, stiffness: 100.0}
contacts:
  - name: c1
    link: finger
    frame: world
    point: [0, 0, 2]
    normal: [0, 1, 0]
    stiffness: [100, 1, 100]
  - name: c2
    link: palm
    frame: world
    point: [0, 2, 1]
    normal: [0, -0.8660254037844386, 0.5]
  - name: c3
    link: palm
    frame: world
    point: [0, 2, 3]
    normal: [0, -0.8660254037844386, -0.5]
load:            # 4 N along +x at d = (0, 1, 2): w = (4, 0, 0, 0, 8, -4)
  force: [4, 0, 0]
  at: [0, 1, 2]
