# A Salisbury (Stanford/JPL) style three-fingered hand, dimensions in metres.
# Palm frame: z is the fingers' rest direction, x points from the thumb (x = -3 cm) to the two
# fingers (x = +3 cm, y = +-2.5 cm); flexion (positive angles) turns a finger towards the others.
name: three-finger
description: 'Salisbury (Stanford/JPL) layout: two fingers and an opposed thumb, three revolute joints
  each (a roll joint about the finger''s rest direction, acting as abduction once the finger is flexed,
  then two parallel flexion joints); knuckle 2 cm, proximal link 5 cm, distal 3.5 cm to the fingertip
  centre, fingertip spheres of 9 mm, contact patch 4 mm; point contacts with friction, so J_h is 9 x 9.'
planar: false
contact_model: pcwf
mu: 0.5
mu_torsion: 0.0
palm:
  capsules:
  - a: [0.03, 0.025, -0.012]
    b: [0.03, -0.025, -0.012]
    radius: 0.012
  - a: [0.03, 0.025, -0.012]
    b: [-0.03, 0.0, -0.012]
    radius: 0.012
  - a: [0.03, -0.025, -0.012]
    b: [-0.03, 0.0, -0.012]
    radius: 0.012
fingers:
- name: finger1
  joints:
  - name: finger1_1
    type: revolute
    axis: [0, 0, 1]
    origin:
      xyz: [0.03, 0.025, 0.0]
      rpy: [0, 0, 0.0]
    limits:
      lower: -1.5708
      upper: 1.5708
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.02]
        radius: 0.01
  - name: finger1_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.02]
      rpy: [0, 0, 0]
    limits:
      lower: -0.6
      upper: 1.8
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.05]
        radius: 0.009
  - name: finger1_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    limits:
      lower: -0.2
      upper: 2.0
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.035]
        radius: 0.008
  tip:
    origin:
      xyz: [0, 0, 0.035]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.009
    patch_radius: 0.004
- name: finger2
  joints:
  - name: finger2_1
    type: revolute
    axis: [0, 0, 1]
    origin:
      xyz: [0.03, -0.025, 0.0]
      rpy: [0, 0, 0.0]
    limits:
      lower: -1.5708
      upper: 1.5708
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.02]
        radius: 0.01
  - name: finger2_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.02]
      rpy: [0, 0, 0]
    limits:
      lower: -0.6
      upper: 1.8
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.05]
        radius: 0.009
  - name: finger2_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    limits:
      lower: -0.2
      upper: 2.0
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.035]
        radius: 0.008
  tip:
    origin:
      xyz: [0, 0, 0.035]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.009
    patch_radius: 0.004
- name: thumb
  joints:
  - name: thumb_1
    type: revolute
    axis: [0, 0, 1]
    origin:
      xyz: [-0.03, 0.0, 0.0]
      rpy: [0, 0, 3.141592653589793]
    limits:
      lower: -1.5708
      upper: 1.5708
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.02]
        radius: 0.01
  - name: thumb_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.02]
      rpy: [0, 0, 0]
    limits:
      lower: -0.6
      upper: 1.8
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.05]
        radius: 0.009
  - name: thumb_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    limits:
      lower: -0.2
      upper: 2.0
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.035]
        radius: 0.008
  tip:
    origin:
      xyz: [0, 0, 0.035]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.009
    patch_radius: 0.004
