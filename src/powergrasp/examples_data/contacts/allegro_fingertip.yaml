# Written by: powergrasp contacts allegro_right_hand --object cylinder --size '0.04 0.2' --pose '0.095 0 0.025 -1.57079633 0 0' --tol 1e-05
# Object: cylinder {'radius': 0.04, 'length': 0.2}, pose [0.095, 0.0, 0.025, -1.57079633, 0.0, 0.0]. Normals point into the object.
configuration:
  joint_1.0: 0.5
  joint_2.0: 0.5
  joint_3.0: 0.83126469
  joint_5.0: 0.5
  joint_6.0: 0.5
  joint_7.0: 0.939168392
  joint_9.0: 0.5
  joint_10.0: 0.5
  joint_11.0: 0.83126469
  joint_12.0: 1.396
  joint_13.0: 0.8
  joint_15.0: 0.9
  joint_14.0: 0.441502209
object: {origin: [0.095, 0, 0.025], shape: cylinder, size: [0.04, 0.2], pose: [0.095, 0, 0.025, -1.57079633, 0, 0]}
contacts:
  - name: link_3.0_tip
    link: link_3.0_tip
    frame: world
    point: [0.0865391227, 0.0502685962, 0.0640949299]
    normal: [0.211521932, -3.13258238e-09, -0.977373251]
    # gap to the object -2.97e-10
  - name: link_7.0_tip
    link: link_7.0_tip
    frame: world
    point: [0.085854069, -3.74423637e-11, 0.063940364]
    normal: [0.228648275, -3.12019738e-09, -0.973509099]
    # gap to the object -1.15e-09
  - name: link_11.0_tip
    link: link_11.0_tip
    frame: world
    point: [0.0865391227, -0.0502685962, 0.0640949302]
    normal: [0.211521933, -3.13258238e-09, -0.977373251]
    # gap to the object -6.12e-10
  - name: link_15.0_tip
    link: link_15.0_tip
    frame: world
    point: [0.10077062, -0.00883996483, -0.0145815607]
    normal: [-0.144265488, 3.17157493e-09, 0.989539018]
    # gap to the object -5.16e-10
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
