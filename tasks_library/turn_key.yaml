id: turn_key
title: Turn a key in a lock
description: >-
  Turn a key (about 10 g) that is inserted in a lock cylinder through a quarter to a full
  turn, pinching its flat bow between the fingers, then pull it out.
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the key's centre of mass. z along the key's blade, pointing into the lock (the
  insertion direction); x across the blade's width, in the plane of the flat bow; y normal
  to the bow (the fingers pinch along +-y). Turning is rotation about z, either way. Author
  the mesh with these axes.
wrench:
  #       f_x  f_y  f_z  m_x   m_y   m_z       (N, N m)
  radii: [1.0, 1.0, 2.0, 0.05, 0.05, 0.3]
  center: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
twist:
  #       v_x    v_y    v_z   w_x   w_y   w_z  (m/s, rad/s)
  radii: [0.002, 0.002, 0.01, 0.05, 0.05, 3.0]
gamma: 0.6
rationale: >-
  Torque: cabinet locks and padlocks turn with well under 0.1 N m, a stiff door cylinder
  throwing a bolt needs up to about 0.3 N m; m_z = 0.3 N m, centred, since keys turn both
  ways (lock and unlock). That torque must pass through a pinch on a thin, flat bow, which
  is where weak grasps fail. Axial: pushing the key fully home against the pin springs and
  pulling it out take up to about 2 N (f_z, centred). The lock holds the key in every other
  direction, so the hand only meets misalignment forces (1 N in x, y) and bending moments
  (0.05 N m). No gravity block: the key weighs 0.1 N and the lock carries it. Twist: the task
  is a large rotation about z (a quarter to a full turn at up to 3 rad/s), which pinch grasps
  struggle to produce without regrasping; the lock forbids almost all other motion, so those
  radii are tiny (v_z = 1 cm/s for insertion and removal). gamma = 0.6: the wrench is modest
  and mostly carried by the lock, while the required rotation range is what makes a grasp
  good or useless, so the task leans to motion.
