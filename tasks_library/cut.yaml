id: cut
title: Cut with a knife
description: >-
  Cut food with a kitchen knife (about 0.1 kg, blade about 0.15 m) by sawing: press the
  edge down into the food while stroking the blade back and forth along its length.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the knife's centre of mass, near the junction of handle and blade. x along the
  blade from the handle to the tip (the sawing direction); z in the blade's plane,
  perpendicular to x, from the edge to the spine (up while cutting: the hand presses with
  -f_z, and gravity acts along -z); y normal to the blade's flat. Author the mesh with these
  axes.
wrench:
  #       f_x  f_y  f_z  m_x  m_y  m_z         (N, N m)
  radii: [5.0, 1.5, 6.0, 0.1, 0.8, 0.12]
  center: [0.0, 0.0, -8.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, -1.0]
twist:
  #       v_x  v_y    v_z   w_x   w_y  w_z     (m/s, rad/s)
  radii: [0.1, 0.005, 0.03, 0.05, 0.5, 0.05]
gamma: 0.4
rationale: >-
  Downward force: cutting vegetables or bread takes 2 to 14 N on the edge (centre f_z =
  -8 N, radius 6 N); the gravity block lets the knife's weight help. Sawing: the stroke drags
  the blade through the food both ways with up to about 5 N (f_x, centred). Side forces are
  small, 1.5 N, and a grasp that yields to them steers the cut off line. Moments: the food
  pushes up on the edge at a point that moves along the blade during a stroke, up to about
  0.06 m either side of the centre of mass, so the pressing force makes up to 14 N x
  0.06 m = 0.8 N m about y, the largest moment and the one a weak pinch loses; the side
  force at the same lever gives 0.09 N m about z (0.12 N m); about the blade's long axis the
  side force acts about 0.02 m below the axis, plus the twist needed to steer, 0.1 N m.
  Twist: sawing translation along x (0.1 m/s of finger and wrist stroke on top of the arm's),
  descent through the food (v_z = 3 cm/s) and rocking the blade about y (0.5 rad/s, the
  rocking chop); the blade must otherwise stay in its plane (v_y, w_x, w_z small). gamma =
  0.4: the forces and the moment about y dominate; the sawing motion is real but modest.
