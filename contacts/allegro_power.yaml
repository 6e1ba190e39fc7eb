# Written by: powergrasp contacts allegro_right_hand --object cylinder --size '0.04 0.2' --pose '0.0511 0 -0.015 -1.57079633 0 0' --tol 1e-05
# Object: cylinder {'radius': 0.04, 'length': 0.2}, pose [0.0511, 0.0, -0.015, -1.57079633, 0.0, 0.0]. Normals point into the object.
configuration:
  joint_1.0: 1.06345423
  joint_2.0: 0.872174146
  joint_3.0: 0.577309851
  joint_5.0: 1.16101782
  joint_6.0: 0.760980002
  joint_7.0: 0.652494381
  joint_9.0: 1.06345423
  joint_10.0: 0.872174146
  joint_11.0: 0.577309851
object: {origin: [0.0511, 0, -0.015]}
contacts:
  - name: palm_link
    link: palm_link
    frame: world
    point: [0.0111, -1.80690532e-12, -0.0150015452]
    normal: [0.999999999, 1.23812931e-13, 3.86299328e-05]
    # gap to the object 0
  - name: link_1.0
    link: link_1.0
    frame: world
    point: [0.0317231576, 0.0591867025, 0.0199933989]
    normal: [0.484421061, -2.80393661e-09, -0.874834976]
    # gap to the object 0
  - name: link_2.0
    link: link_2.0
    frame: world
    point: [0.0653043036, 0.0593966466, 0.0223930173]
    normal: [-0.35510759, -2.99621224e-09, -0.934825438]
    # gap to the object 0
  - name: link_3.0_tip
    link: link_3.0_tip
    frame: world
    point: [0.0877706763, 0.044139715, 0.000976905105]
    normal: [-0.916766907, -1.28019086e-09, -0.399422631]
    # gap to the object -9.16e-10
  - name: link_5.0
    link: link_5.0
    frame: world
    point: [0.0351042533, 1.22852343e-11, 0.0216624616]
    normal: [0.399893667, -2.93767456e-09, -0.916561539]
    # gap to the object 1.1e-06
  - name: link_6.0
    link: link_6.0
    frame: world
    point: [0.0648600975, 1.39440594e-11, 0.0225587502]
    normal: [-0.344002437, -3.009492e-09, -0.938968755]
    # gap to the object 0
  - name: link_7.0_tip
    link: link_7.0_tip
    frame: world
    point: [0.0886602261, -1.32268872e-11, -0.00124393172]
    normal: [-0.939005653, -1.10224055e-09, -0.343901707]
    # gap to the object -4.49e-10
  - name: link_9.0
    link: link_9.0
    frame: world
    point: [0.0317231576, -0.0591867025, 0.0199933993]
    normal: [0.48442106, -2.80393661e-09, -0.874834977]
    # gap to the object 0
  - name: link_10.0
    link: link_10.0
    frame: world
    point: [0.0653043036, -0.0593966466, 0.0223930177]
    normal: [-0.35510759, -2.99621224e-09, -0.934825438]
    # gap to the object 0
  - name: link_11.0_tip
    link: link_11.0_tip
    frame: world
    point: [0.0877706764, -0.0441397151, 0.000976905205]
    normal: [-0.916766909, -1.28019084e-09, -0.399422627]
    # gap to the object -1.03e-09
