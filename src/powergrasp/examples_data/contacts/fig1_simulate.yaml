# Fig. 1 of the paper, set up for `powergrasp simulate` (figs. 4 and 5). Units: m, N, N*m, s.
# Same grasp as fig1.yaml. Try: --y0 auto --y0=-11.9 (an over-estimate of the squeeze) --plot fig45.png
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
history:         # 1 N more along +x at the same point from t = 0.6 s (total 5 N)
  - {kind: step, time: 0.6, force: [1, 0, 0], at: [0, 1, 2]}
controller:
  method: gradient   # eq. (31); Z = 1
  zeta: 0.1          # [1/s]; the Hessian of V is about 165 here, so zeta * dt * 165 ~ 0.17 per step (try --zeta 0.3)
  dt: 0.01
  duration: 1.2
  y0: auto
  compensation: servo
