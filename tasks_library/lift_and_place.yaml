id: lift_and_place
title: Lift and place
description: >-
  Pick an object (sized for about 0.5 kg: a full mug, a box) off a table, carry it upright
  and set it down elsewhere. The arm makes the transport; the grasp must hold the weight and
  the inertial loads and level the object before it touches down.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the centre of mass. z vertically up while the object is carried upright (gravity
  acts along -z); x and y horizontal, along the object's mesh axes. Author the mesh upright.
wrench:
  #       f_x  f_y  f_z  m_x   m_y   m_z       (N, N m)
  radii: [2.0, 2.0, 3.0, 0.2, 0.2, 0.05]
  center: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, -1.0]
twist:
  #       v_x   v_y   v_z   w_x  w_y  w_z      (m/s, rad/s)
  radii: [0.02, 0.02, 0.02, 0.3, 0.3, 0.1]
gamma: 0.25
rationale: >-
  The dominant requirement is the weight: the gravity block puts +m g on f_z (4.9 N for
  0.5 kg), and the ellipsoid around it covers the transport. Forces: an arm moving the
  object at up to about 4 m/s^2 horizontally needs m a = 2 N in x and y; vertically the
  lift-off jerk and the deceleration before set-down add up to about 6 m/s^2, 3 N, so f_z
  spans [m g - 3, m g + 3] N. Inertial forces act at the centre of mass and make no moment
  there; moments come from a tilted touch-down, when one edge meets the table first: up to
  about 4 N at 0.05 m (half the object's width) is 0.2 N m about x and y; about z only a
  brush against an obstacle, 0.05 N m. For heavier objects scale the force radii with the
  mass. Twist: the fingers do little of the motion (the arm carries the object); they must
  level it before touch-down (0.3 rad/s about x and y) and absorb small position errors
  (2 cm/s); yaw barely matters (0.1 rad/s). gamma = 0.25: dropping the object is the failure
  that matters, so stability leads.
