# An Allegro-like four-fingered hand, dimensions in metres (Allegro: 16.4, 54, 38.4 mm links,
# a ~44 mm distal link with a 12 mm fingertip). Palm frame: z is the fingers' rest direction,
# fingers at x = 0 (y = 45, 0, -45 mm), the opposed thumb at x = -5 cm; positive flexion turns a
# finger towards the thumb and the thumb towards the fingers.
name: four-finger
description: 'Allegro-like hand: index, middle and ring fingers 45 mm apart and an opposed thumb, four
  revolute joints each (abduction about the palm normal, three parallel flexion joints); links 16.4 mm,
  54 mm, 38.4 mm and 44 mm to the fingertip centre, fingertip spheres of 12 mm, contact patch 5 mm, Allegro''s
  joint ranges; the thumb repeats the finger chain (the real thumb''s first joints differ). Point contacts
  with friction: J_h is 12 x 16.'
planar: false
contact_model: pcwf
mu: 0.5
mu_torsion: 0.0
palm:
  capsules:
  - a: [0.0, 0.045, -0.012]
    b: [0.0, -0.045, -0.012]
    radius: 0.012
  - a: [0.0, 0.045, -0.012]
    b: [-0.05, 0.0, -0.012]
    radius: 0.012
  - a: [0.0, -0.045, -0.012]
    b: [-0.05, 0.0, -0.012]
    radius: 0.012
fingers:
- name: index
  joints:
  - name: index_0
    type: revolute
    axis: [1, 0, 0]
    origin:
      xyz: [0.0, 0.045, 0.0]
      rpy: [0, 0, 0.0]
    limits:
      lower: -0.47
      upper: 0.47
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0164]
        radius: 0.0098
  - name: index_1
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0164]
      rpy: [0, 0, 0]
    limits:
      lower: -0.196
      upper: 1.61
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.054]
        radius: 0.0098
  - name: index_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.054]
      rpy: [0, 0, 0]
    limits:
      lower: -0.174
      upper: 1.709
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0384]
        radius: 0.0098
  - name: index_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0384]
      rpy: [0, 0, 0]
    limits:
      lower: -0.227
      upper: 1.618
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.044]
        radius: 0.0098
  tip:
    origin:
      xyz: [0, 0, 0.044]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.012
    patch_radius: 0.005
    pad_direction: [0, 0, 1]
    pad_cone: 1.75
- name: middle
  joints:
  - name: middle_0
    type: revolute
    axis: [1, 0, 0]
    origin:
      xyz: [0.0, 0.0, 0.0]
      rpy: [0, 0, 0.0]
    limits:
      lower: -0.47
      upper: 0.47
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0164]
        radius: 0.0098
  - name: middle_1
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0164]
      rpy: [0, 0, 0]
    limits:
      lower: -0.196
      upper: 1.61
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.054]
        radius: 0.0098
  - name: middle_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.054]
      rpy: [0, 0, 0]
    limits:
      lower: -0.174
      upper: 1.709
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0384]
        radius: 0.0098
  - name: middle_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0384]
      rpy: [0, 0, 0]
    limits:
      lower: -0.227
      upper: 1.618
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.044]
        radius: 0.0098
  tip:
    origin:
      xyz: [0, 0, 0.044]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.012
    patch_radius: 0.005
    pad_direction: [0, 0, 1]
    pad_cone: 1.75
- name: ring
  joints:
  - name: ring_0
    type: revolute
    axis: [1, 0, 0]
    origin:
      xyz: [0.0, -0.045, 0.0]
      rpy: [0, 0, 0.0]
    limits:
      lower: -0.47
      upper: 0.47
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0164]
        radius: 0.0098
  - name: ring_1
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0164]
      rpy: [0, 0, 0]
    limits:
      lower: -0.196
      upper: 1.61
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.054]
        radius: 0.0098
  - name: ring_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.054]
      rpy: [0, 0, 0]
    limits:
      lower: -0.174
      upper: 1.709
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0384]
        radius: 0.0098
  - name: ring_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0384]
      rpy: [0, 0, 0]
    limits:
      lower: -0.227
      upper: 1.618
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.044]
        radius: 0.0098
  tip:
    origin:
      xyz: [0, 0, 0.044]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.012
    patch_radius: 0.005
    pad_direction: [0, 0, 1]
    pad_cone: 1.75
- name: thumb
  joints:
  - name: thumb_0
    type: revolute
    axis: [1, 0, 0]
    origin:
      xyz: [-0.05, 0.0, 0.0]
      rpy: [0, 0, 3.141592653589793]
    limits:
      lower: -0.47
      upper: 0.47
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0164]
        radius: 0.0098
  - name: thumb_1
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0164]
      rpy: [0, 0, 0]
    limits:
      lower: -0.196
      upper: 1.61
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.054]
        radius: 0.0098
  - name: thumb_2
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.054]
      rpy: [0, 0, 0]
    limits:
      lower: -0.174
      upper: 1.709
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.0384]
        radius: 0.0098
  - name: thumb_3
    type: revolute
    axis: [0, -1, 0]
    origin:
      xyz: [0, 0, 0.0384]
      rpy: [0, 0, 0]
    limits:
      lower: -0.227
      upper: 1.618
    link:
      capsules:
      - a: [0, 0, 0]
        b: [0, 0, 0.044]
        radius: 0.0098
  tip:
    origin:
      xyz: [0, 0, 0.044]
      rpy: [0, 0, 0]
    shape: sphere
    radius: 0.012
    patch_radius: 0.005
    pad_direction: [0, 0, 1]
    pad_cone: 1.75
