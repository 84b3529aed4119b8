id: screw_driving
title: Drive a screw with a screwdriver
description: >-
  Turn a hand screwdriver (about 0.1 kg, shaft about 0.1 m) to drive a small screw down into
  a horizontal part: push the bit into the screw head so it does not cam out, and turn it
  through many revolutions.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the screwdriver's centre of mass. z along the shaft, from the handle towards the
  tip: the hand pushes along +z, and for a right-hand thread the tightening torque and the
  tightening rotation are along +z. x and y across the shaft. Driving downwards, gravity acts
  along +z. Author the mesh with these axes.
wrench:
  #       f_x  f_y  f_z  m_x  m_y  m_z         (N, N m)
  radii: [2.0, 2.0, 6.0, 0.1, 0.1, 0.35]
  center: [0.0, 0.0, 8.0, 0.0, 0.0, 0.25]
  gravity:
    direction: [0.0, 0.0, 1.0]
twist:
  #       v_x    v_y    v_z    w_x   w_y   w_z   (m/s, rad/s)
  radii: [0.002, 0.002, 0.005, 0.05, 0.05, 5.0]
gamma: 0.5
rationale: >-
  Torque: tightening small wood and machine screws by hand takes up to about 0.5 N m; the
  centre m_z = 0.25 N m with radius 0.35 N m covers [-0.1, +0.6] N m, i.e. tightening with a
  margin and a little reverse torque to re-seat the bit. Push: the bit must be held in the
  head against cam-out with an axial force that grows with the torque; the centre f_z = 8 N
  with radius 6 N covers 2 to 14 N. The gravity block takes the tool's weight off the push:
  with gravity along +z the hand supplies m g less (1 N for 0.1 kg). Lateral forces of up to
  2 N keep the bit aligned, and at the 0.05-0.1 m from the centre of mass to the tip they
  make the bending moments m_x, m_y of 0.1 N m. Twist: the task is rotation about the axis;
  5 rad/s (0.8 rev/s) is brisk turning, which a grasp can only reach over large finger
  strokes or with regrasps, so the w_z radius is what separates good grasps. v_z = 5 mm/s
  follows the screw as it advances (a 1 mm pitch at 0.8 rev/s is under 1 mm/s) and seats the
  bit; everything else should stay still (2 mm/s, 0.05 rad/s). gamma = 0.5: force and motion
  are about the same axis and either one failing (cam-out, stalled rotation) fails the task.
