# The bundled Allegro power grasp (contacts/allegro_power.yaml: same cylinder, same configuration, same settings)
# with the touching regions: line contacts (two ends each) where the palm and the middle finger's phalanges lie
# along the cylinder, one point where a link touches it at a spot (index, ring and thumb: splayed or rotated). Made by
#   powergrasp contacts allegro_right_hand --object cylinder --size '0.04 0.2' \
#     --pose '0.0511 0 -0.005 -1.57079633 0 0' --tol 1e-05 --configuration contacts/allegro_power.yaml \
#     -o contacts/allegro_power_lines.yaml
# (its first line, the editor's schema comment with this machine's path, left out), then the settings block of
# contacts/allegro_power.yaml appended unchanged. Compared with the one-point grasp in docs/line-contacts.md.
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
hand: {name: allegro_hand_right, fingerprint: sha256:071af127075a1684}
object: {origin: [0.0511, 0, -0.005], shape: cylinder, size: [0.04, 0.2], pose: [0.0511, 0, -0.005, -1.57079633, 0, 0]}
contacts:
  - name: palm_link#1
    link: palm_link
    frame: world
    point: [0.0111, 0.0565, -0.00500118809]
    normal: [1, 9.51846638e-14, 2.96978444e-05]
    # palm_link line contact, end 1 of 2, length 0.113
    # gap to the object 1.8e-11
  - name: palm_link#2
    link: palm_link
    frame: world
    point: [0.0111, -0.0565, -0.00500118763]
    normal: [1, 9.51761916e-14, 2.96952011e-05]
    # palm_link line contact, end 2 of 2, length 0.113
    # gap to the object 1.76e-11
  - name: link_1.0
    link: link_1.0
    frame: world
    point: [0.022193172, 0.0594189076, 0.0226476995]
    normal: [0.722670699, -2.21534344e-09, -0.691192492]
    # link_1.0 point contact (touching region 0.0017 across)
    # gap to the object 0
  - name: link_2.0
    link: link_2.0
    frame: world
    point: [0.0642777118, 0.0603042557, 0.0327670213]
    normal: [-0.329442795, -3.02618028e-09, -0.944175537]
    # link_2.0 point contact (touching region 0.0017 across)
    # gap to the object 0
  - name: link_3.0
    link: link_3.0
    frame: world
    point: [0.073305083, 0.0599108609, 0.0282706218]
    normal: [-0.555127074, -2.66589464e-09, -0.831765551]
    # link_3.0 point contact (touching region 0.0017 across)
    # gap to the object 1e-06
  - name: link_5.0#1
    link: link_5.0
    frame: world
    point: [0.025357903, 0.01375, 0.0256160814]
    normal: [0.643552426, -2.45319271e-09, -0.765402035]
    # link_5.0 line contact, end 1 of 2, length 0.0275
    # gap to the object 9.99e-07
  - name: link_5.0#2
    link: link_5.0
    frame: world
    point: [0.0253579134, -0.01375, 0.0256160902]
    normal: [0.643552164, -2.45319341e-09, -0.765402255]
    # link_5.0 line contact, end 2 of 2, length 0.0275
    # gap to the object 9.99e-07
  - name: link_6.0#1
    link: link_6.0
    frame: world
    point: [0.0651458007, 0.01375, 0.0324528434]
    normal: [-0.351145017, -3.00100595e-09, -0.936321086]
    # link_6.0 line contact, end 1 of 2, length 0.0275
    # gap to the object 7.93e-07
  - name: link_6.0#2
    link: link_6.0
    frame: world
    point: [0.0651457893, -0.01375, 0.0324528478]
    normal: [-0.351144733, -3.00100629e-09, -0.936321193]
    # link_6.0 line contact, end 2 of 2, length 0.0275
    # gap to the object 7.93e-07
  - name: link_7.0#1
    link: link_7.0
    frame: world
    point: [0.0777036318, 0.01375, 0.0248705001]
    normal: [-0.665090794, -2.39345108e-09, -0.746762503]
    # link_7.0 line contact, end 1 of 2, length 0.0275
    # gap to the object 8.66e-07
  - name: link_7.0#2
    link: link_7.0
    frame: world
    point: [0.0777036271, -0.01375, 0.0248705043]
    normal: [-0.665090678, -2.39345141e-09, -0.746762606]
    # link_7.0 line contact, end 2 of 2, length 0.0275
    # gap to the object 8.66e-07
  - name: link_9.0
    link: link_9.0
    frame: world
    point: [0.022193172, -0.0594189077, 0.0226476999]
    normal: [0.722670699, -2.21534344e-09, -0.691192492]
    # link_9.0 point contact (touching region 0.0017 across)
    # gap to the object 0
  - name: link_10.0
    link: link_10.0
    frame: world
    point: [0.0642777118, -0.0603042557, 0.0327670217]
    normal: [-0.329442795, -3.02618028e-09, -0.944175537]
    # link_10.0 point contact (touching region 0.0017 across)
    # gap to the object 0
  - name: link_11.0
    link: link_11.0
    frame: world
    point: [0.073305083, -0.0599108609, 0.0282706222]
    normal: [-0.555127075, -2.66589464e-09, -0.83176555]
    # link_11.0 point contact (touching region 0.0017 across)
    # gap to the object 0
  - name: link_14.0
    link: link_14.0
    frame: world
    point: [0.0683340201, 0.0128521127, -0.0410969328]
    normal: [-0.430850502, 2.89236009e-09, 0.902423318]
    # link_14.0 point contact (touching region 0.00177 across)
    # gap to the object 0
  - name: link_15.0
    link: link_15.0
    frame: world
    point: [0.0805042408, 0.00522317184, -0.0321180867]
    normal: [-0.735106019, 2.17290683e-09, 0.677952167]
    # link_15.0 point contact (touching region 0.00203 across)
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
