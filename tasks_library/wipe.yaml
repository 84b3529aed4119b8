id: wipe
title: Wipe a surface
description: >-
  Wipe or polish a surface (a table) with a sponge or pad (about 0.1 kg wet, pad radius about
  0.04 m): keep a sustained normal force while moving the pad in the surface plane in strokes
  and circles.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the pad's centre of mass, about 0.025 m above the wiped surface. z along the
  surface normal, pointing away from the surface (the hand presses with -f_z; on a table,
  gravity acts along -z); x and y in the surface plane, x along the main stroke.
wrench:
  #       f_x  f_y  f_z  m_x  m_y  m_z         (N, N m)
  radii: [7.0, 7.0, 5.0, 0.2, 0.2, 0.2]
  center: [0.0, 0.0, -10.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, -1.0]
twist:
  #       v_x  v_y  v_z   w_x  w_y  w_z        (m/s, rad/s)
  radii: [0.1, 0.1, 0.01, 0.2, 0.2, 1.0]
gamma: 0.4
rationale: >-
  Normal force: wiping presses with 5 to 15 N (centre f_z = -10 N, radius 5 N); on a table
  the gravity block lets the pad's weight do part of it (the hand supplies m g less). Friction:
  a wet sponge on a table has mu of about 0.5, so the tangential drag reaches 0.5 x 15 = 7.5 N;
  strokes go in any direction in the plane, so f_x = f_y = 7 N. Moments: the drag acts at the
  surface, 0.025 m below the centre of mass, which makes 7 N x 0.025 m = 0.18 N m about the
  horizontal axes (m_x, m_y = 0.2 N m); turning the pad during circular strokes meets the
  torsional friction of the contact patch, about (2/3) mu N a = 0.2 N m. Twist: planar
  motion, v_x, v_y (0.1 m/s of finger- and wrist-scale stroke on top of the arm's) and
  rotation about the normal (1 rad/s); the pad must follow the surface (v_z = 1 cm/s) and
  stay flat on it (0.2 rad/s about x and y). gamma = 0.4: the sustained force and the drag
  are what the grasp must carry; most of the motion comes from the arm.
