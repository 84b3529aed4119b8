id: press_fit
title: Press fit
description: >-
  Press a small part (a dowel pin, a small bearing, about 0.05 kg) down into a light
  interference fit in a housing: a large axial force over a short, slow stroke.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the part's centre of mass. z along the insertion axis, in the insertion
  direction (the hand pushes along +z; pressing downwards, gravity acts along +z); x and y
  across it. Author the mesh with these axes.
wrench:
  #       f_x  f_y  f_z   m_x   m_y   m_z      (N, N m)
  radii: [3.0, 3.0, 15.0, 0.15, 0.15, 0.05]
  center: [0.0, 0.0, 20.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, 1.0]
twist:
  #       v_x    v_y    v_z    w_x   w_y   w_z   (m/s, rad/s)
  radii: [0.001, 0.001, 0.005, 0.01, 0.01, 0.01]
gamma: 0.1
rationale: >-
  Axial force: a light interference fit (a steel pin into plastic, a small bearing with a
  transition fit) takes tens of newtons; the centre f_z = 20 N with radius 15 N covers 5 to
  35 N, the upper end near what a strong fingertip grasp delivers. The gravity block takes the
  part's (small) weight off the push. Lateral forces and moments come from misalignment: a
  part tilted in its bore sees side forces of about 10% of the axial force (3 N) and an
  off-centre reaction of 35 N at up to about 4 mm (0.15 N m about x and y); about the axis
  only friction torque from seating, 0.05 N m. Twist: the stroke is a few millimetres at
  5 mm/s; everything else must be held still, 1 mm/s and 0.01 rad/s. gamma = 0.1: almost
  purely a force task, in which a grasp that yields or slips under the axial load fails and
  dexterity buys nothing.
