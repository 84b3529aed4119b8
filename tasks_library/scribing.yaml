id: scribing
title: Scribing with a pencil
description: >-
  Write or draw with a pencil (about 6 g, 0.17 m long, 3.5 mm radius) held near the lead:
  press the lead onto the paper and move it over the page by rotating the pencil in the
  fingers (Example 3-3, Figure 8).
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the pencil's centre of mass. x along the pencil axis, pointing from the lead to
  the back end (the hand presses the lead onto the paper with -f_x); y and z perpendicular
  to the axis, right-handed. The lead is about L = 0.07 m from the centre of mass along -x,
  so omega_z moves it along y and omega_y along z. Author the mesh with these axes.
wrench:
  #       f_x  f_y  f_z  m_x   m_y   m_z       (N, N m)
  radii: [2.0, 0.6, 0.6, 0.05, 0.08, 0.04]
  center: [-1.5, 0.0, 0.0, 0.0, 0.0, 0.0]
twist:
  #       v_x   v_y   v_z   w_x  w_y  w_z      (m/s, rad/s)
  radii: [0.01, 0.02, 0.02, 0.2, 2.0, 2.0]
gamma: 0.7
rationale: >-
  Wrench, (3.0-2a): long in f_x, then tau_x and tau_y. The term (f_x + c) centres the
  ellipsoid at f_x = -c: c = 1.5 N with radius 2 N covers pressing forces from 0 to 3.5 N
  along -x (light to firm writing) and leaves 0.5 N of +f_x for lifting the lead. The lead's
  drag is the friction of graphite on paper, mu of about 0.15-0.2 times the pressing force,
  so at most 0.6 N in y or z: f_y, f_z = 0.6 N, the "flat" directions. Moments, compared as
  forces at the lead (divided by L = 0.07 m): tau_z = 0.04 N m is the drag along y at the
  lead (0.6 N x 0.07 m); tau_y = 0.08 N m (1.1 N at the lead) is the drag along z plus the
  share of the pressing force a pencil tilted from its axis puts into the y-moment; tau_x =
  0.05 N m (0.7 N at the lead) is torsion about the pencil axis. The paper ranks tau_x and
  tau_y above the remaining components without deriving it; the drag alone would make
  tau_y and tau_z symmetric and give a centred point lead no torsion at all, so these two
  numbers follow the paper's ranking rather than a derivation: we read tau_x as the torque to
  keep the pencil from rolling under the off-axis drag of a worn, chisel-shaped lead (and to
  roll it on purpose to keep an edge). The result, f_x (2.0) > tau_y/L (1.1) > tau_x/L (0.7)
  > f_y = f_z (0.6) >= tau_z/L (0.57), is the paper's ordering. No gravity block: the weight,
  0.06 N, is 2% of the pressing force and its direction in the pencil frame changes as the
  pencil moves. Twist, (3.0-2b): long in omega_y and omega_z, flat elsewhere. 2 rad/s about
  the centre of mass moves the lead at 0.14 m/s, brisk handwriting; translations of the whole
  pencil (0.01-0.02 m/s, i.e. 0.3 rad/s at the lead's lever arm) and rolling about the axis
  (0.2 rad/s) are an order of magnitude smaller. gamma = 0.7: the paper's first requirement
  is "good dexterity at the lead"; the forces are small.
source: "Example 3-3, (3.0-2a), (3.0-2b), Figure 8"
