id: pour
title: Pour from a container
description: >-
  Tilt a full container (sized for up to about 0.4 kg with its contents: a cup, a small
  bottle or jug) about a horizontal axis through about 90 degrees, pouring its liquid over
  the rim, then tilt it back.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the centre of mass of the container as meshed. z along the container's axis,
  out of the opening; x the tilt axis, parallel to the rim at the spout; y completes the
  frame, and the liquid leaves over the rim on the -y side. Tilting to pour is a positive
  rotation about x by theta, under which gravity in the task frame is (0, -sin theta,
  -cos theta). Author the mesh upright, spout on the -y side.
wrench:
  #       f_x  f_y  f_z  m_x   m_y   m_z       (N, N m)
  radii: [1.0, 3.5, 3.5, 0.15, 0.05, 0.05]
  center: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, -1.0, -1.0]  # the 45 degree tilt, mid-pour; normalised on load
twist:
  #       v_x   v_y   v_z   w_x  w_y  w_z      (m/s, rad/s)
  radii: [0.01, 0.03, 0.03, 1.0, 0.1, 0.1]
gamma: 0.4
rationale: >-
  Weight: in the container's own frame gravity turns from -z towards -y as it tilts, so the
  force the hand supplies, m g (0, sin theta, cos theta), sweeps a quarter circle of radius
  m g in the y-z plane over theta in [0, 90] degrees. The gravity block fixes the centre at
  the mid-pour direction (theta = 45 degrees, direction (0, -1, -1) normalised), and the
  radii f_y = f_z = 3.5 N cover the rest of the arc: its ends are 2 sin(22.5 deg) m g =
  0.77 m g = 3.0 N from the centre for 0.4 kg, plus 0.5 N for accelerations; f_x, along the
  tilt axis, sees only lateral accelerations (1 N). For heavier containers scale f_y and f_z
  with m g. Moments: the frame's origin is the container's (mesh) centre of mass, but the
  liquid's centre of mass is elsewhere and moves as it sloshes towards the rim: up to 0.03 m
  for 0.3 kg of liquid is 0.09 N m about the tilt axis, plus about 0.04 N m from the liquid
  sitting below the origin while gravity has a y component; m_x = 0.15 N m. Sloshing across
  the tilt plane is small (m_y, m_z = 0.05 N m). Twist: the pour is a rotation about x, up
  to 1 rad/s (90 degrees in about 1.5 s, and fast enough to stop the flow), with small
  translations in the tilt plane (3 cm/s) to keep the spout over the target; everything else
  is held still. gamma = 0.4: a full container with a shifting load must not slip, which
  leans the task to stability; the w_x radius still rewards grasps that can trim the tilt
  with the fingers rather than the wrist.
