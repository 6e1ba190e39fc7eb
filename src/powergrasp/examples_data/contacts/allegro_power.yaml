# Written by: powergrasp contacts allegro_right_hand --object cylinder --size '0.04 0.2' --pose '0.0511 0 -0.005 -1.57079633 0 0' --tol 1e-05
# Object: cylinder {'radius': 0.04, 'length': 0.2}, pose [0.0511, 0.0, -0.005, -1.57079633, 0.0, 0.0]. Normals point into the object.
configuration:
  joint_1.0: 0.761211611
  joint_2.0: 1.14652515
  joint_3.0: 0.253087424
  joint_5.0: 0.871662387
  joint_6.0: 1.05795442
  joint_7.0: 0.368800894
  joint_9.0: 0.761211611
  joint_10.0: 1.14652515
  joint_11.0: 0.253087424
  joint_12.0: 1.39
  joint_13.0: 0.9
  joint_14.0: 0.664406041
  joint_15.0: 0.449735253
object: {origin: [0.0511, 0, -0.005], shape: cylinder, size: [0.04, 0.2], pose: [0.0511, 0, -0.005, -1.57079633, 0, 0]}
contacts:
  - name: palm_link
    link: palm_link
    frame: world
    point: [0.0111000338, -1.8616688e-12, -0.00505198214]
    normal: [0.999999156, 4.16520323e-12, 0.00129955344]
    # gap to the object 0
  - name: link_1.0
    link: link_1.0
    frame: world
    point: [0.022193172, 0.0594189076, 0.0226476995]
    normal: [0.722670699, -2.21534344e-09, -0.691192492]
    # gap to the object 0
  - name: link_2.0
    link: link_2.0
    frame: world
    point: [0.0642777118, 0.0603042557, 0.0327670213]
    normal: [-0.329442795, -3.02618028e-09, -0.944175537]
    # gap to the object 0
  - name: link_3.0
    link: link_3.0
    frame: world
    point: [0.073305083, 0.0599108609, 0.0282706218]
    normal: [-0.555127074, -2.66589464e-09, -0.831765551]
    # gap to the object 1e-06
  - name: link_5.0
    link: link_5.0
    frame: world
    point: [0.0253589512, 1.15340893e-11, 0.0256169627]
    normal: [0.643526221, -2.45326332e-09, -0.765424068]
    # gap to the object 0
  - name: link_6.0
    link: link_6.0
    frame: world
    point: [0.0651126342, 1.45576366e-11, 0.032465265]
    normal: [-0.350315854, -3.00200126e-09, -0.936631626]
    # gap to the object 0
  - name: link_7.0
    link: link_7.0
    frame: world
    point: [0.0776990399, 1.04512132e-11, 0.0248745892]
    normal: [-0.664975997, -2.39377872e-09, -0.746864729]
    # gap to the object 0
  - name: link_9.0
    link: link_9.0
    frame: world
    point: [0.022193172, -0.0594189077, 0.0226476999]
    normal: [0.722670699, -2.21534344e-09, -0.691192492]
    # gap to the object 0
  - name: link_10.0
    link: link_10.0
    frame: world
    point: [0.0642777118, -0.0603042557, 0.0327670217]
    normal: [-0.329442795, -3.02618028e-09, -0.944175537]
    # gap to the object 0
  - name: link_11.0
    link: link_11.0
    frame: world
    point: [0.073305083, -0.0599108609, 0.0282706222]
    normal: [-0.555127075, -2.66589464e-09, -0.83176555]
    # gap to the object 0
  - name: link_14.0
    link: link_14.0
    frame: world
    point: [0.0683340201, 0.0128521127, -0.0410969328]
    normal: [-0.430850502, 2.89236009e-09, 0.902423318]
    # gap to the object 0
  - name: link_15.0
    link: link_15.0
    frame: world
    point: [0.0805042408, 0.00522317184, -0.0321180867]
    normal: [-0.735106019, 2.17290683e-09, 0.677952167]
    # gap to the object 0
# --- settings appended by examples/allegro_grasps.py (identical in allegro_power.yaml and
# allegro_fingertip.yaml, so the two grasps are comparable) ---
# mu 0.8: rubber-padded links; f_min 0.2 N (keep every contact loaded); f_max 10 N (a moderate force
# for the Allegro's links). K uniform: a scalar K changes nothing (it scales K D and K G^T alike).
defaults: {mu: 0.8, f_min: 0.2, f_max: 10.0, stiffness: 1.0}
load:            # the cylinder's weight: 0.3 kg x 9.81 m/s^2 = 2.943 N along -y of the hand
  force: [0, -2.943, 0]   # (palm vertical, index finger up: a bottle held upright)
history:         # `powergrasp simulate`: 50 % more weight at t = 0.5 s (it is being filled), then shaken
  - {kind: step, time: 0.5, force: [0, -1.472, 0]}
  - {kind: sine, start: 1.0, end: 2.0, period: 0.5, force: [0, 0, 1.5]}   # 1.5 N up and down at 2 Hz
controller:
  method: newton
  zeta: 20         # [1/s]
  dt: 0.01
  duration: 2.0
  y0: auto
  compensation: servo
