id: hand_over
title: Hand an object over to a person
description: >-
  Hold an object (sized for about 0.5 kg) still in the air while a person grasps it and
  pulls it away; release follows once the person holds it, so the grasp must resist pulls
  from any direction until then.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the centre of mass. z vertically up while the object is held upright (gravity
  acts along -z); x and y horizontal along the object's mesh axes. The receiver may approach
  from any side, so the axes carry no further meaning.
wrench:
  #       f_x  f_y  f_z  m_x   m_y   m_z       (N, N m)
  radii: [5.0, 5.0, 5.0, 0.25, 0.25, 0.25]
  center: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, -1.0]
twist:
  #       v_x   v_y   v_z   w_x  w_y  w_z      (m/s, rad/s)
  radii: [0.02, 0.02, 0.02, 0.2, 0.2, 0.2]
gamma: 0.2
rationale: >-
  Weight: the gravity block puts +m g on f_z (4.9 N for 0.5 kg). External pulls: before the
  giver lets go, a receiver typically pulls with a few newtons, which is the cue for release;
  5 N in any direction covers it, and the direction is unknown, so the ellipsoid is a ball in
  force. The receiver grasps away from the centre of mass, about 0.05 m for a hand-sized
  object, so the pull also makes moments up to 5 N x 0.05 m = 0.25 N m about any axis (a ball
  in moment too, i.e. isotropic with a 0.05 m torque scale). Twist: little motion; the fingers
  only yield a little (2 cm/s, 0.2 rad/s in every direction) while the person takes the load.
  gamma = 0.2: holding on until the receiver has the object is the whole task; dropping it
  mid hand-over is the failure that matters.
