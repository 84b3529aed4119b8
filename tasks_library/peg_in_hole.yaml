id: peg_in_hole
title: Peg-in-hole insertion
description: >-
  Insert a cylindrical peg (about 0.1 kg, 0.1 m long, 10 mm radius) horizontally into a
  close-fitting hole in a vertical face. The hand follows a planned path until a misalignment
  makes the peg collide with the hole; the grasp must then resist the collision wrenches and
  make the small corrective motions (Example 3-1, Figure 7).
dimension: 6
frame: mesh_at_com
axes: >-
  Origin at the peg's centre of mass. y along the peg axis, pointing out of the hole (the
  insertion moves the peg along -y and the hand pushes it in with -f_y); z vertically up
  (gravity acts along -z); x horizontal, across the hole, completing a right-handed frame.
  The peg's tip is about L = 0.04 m from the centre of mass along -y. Author the mesh with
  these axes.
wrench:
  #       f_x   f_y   f_z   m_x   m_y   m_z       (N, N m)
  radii: [4.0, 10.0, 3.0, 0.24, 0.02, 0.32]
  center: [0.0, -6.0, 0.0, 0.0, 0.0, 0.0]
  gravity:
    direction: [0.0, 0.0, -1.0]
    acceleration: 9.81
twist:
  #       v_x    v_y   v_z   w_x  w_y  w_z        (m/s, rad/s)
  radii: [0.005, 0.05, 0.02, 0.5, 0.1, 0.1]
gamma: 0.6
rationale: >-
  Wrench, (3.0-1a). The paper ranks the likelihood of collision wrenches as -f_y, then
  +-tau_z, +-tau_x, +-f_x, +-f_z, +-tau_y, and +f_y last, and writes the ellipsoid with
  r1..r6 on (f_y, tau_z, tau_x, f_z, f_x, tau_y). The scanned text then says "r_i >= r_j
  whenever i >= j"; taken literally that makes r6 (tau_y, nearly the least likely direction)
  the largest and r1 (-f_y, the most likely) the smallest, contradicting the ranking it
  was derived from, so we read it as decreasing (r_i >= r_j whenever i <= j). The printed
  term order also pairs r4 with f_z and r5 with f_x, while the ranking puts f_x above f_z;
  we follow the ranking, because it is self-consistent: tau_z is the moment about the centre
  of mass of an x-directed force at the peg tip and tau_x that of a z-directed one, so
  ranking tau_z above tau_x already ranks x-plane collisions above z-plane ones. In force
  terms at the tip (moments divided by the lever arm L = 0.04 m) the radii are therefore
  10 (f_y) > 8 (tau_z) > 6 (tau_x) > 4 (f_x) > 3 (f_z) > 0.5 (tau_y) N; re-ordered into our
  (f_x, f_y, f_z, m_x, m_y, m_z) that is (4, 10, 3, 6 L, 0.5 L, 8 L) = (4, 10, 3, 0.24, 0.02,
  0.32). tau_y = 0.02 N m is also the torsion of about 2 N of rim friction at the 10 mm peg
  radius, which is all a round peg sees about its own axis. Centre: (3.0-1a) has (f_y + c1), a centre
  at f_y = -c1 (the text's "centered at (0, c1, c2, ...)" drops the sign; we follow the
  equation). c1 = 6 N shifts the f_y range to [-16, +4] N: pushing in against a jam needs up
  to 16 N, while +f_y (pulling back against friction) is the least likely and needs only 4 N,
  which is the paper's "c1 large when collision forces in +f_y are very unlikely". c2 is the
  peg's weight, modelled by the gravity block rather than a number: the hand supplies
  +m g on f_z (0.98 N for 0.1 kg), which is the (f_z - c2) of (3.0-1a) with c2 = m g. Twist,
  (3.0-1b). The paper says delta_2 (v_y), delta_3 (v_z) and delta_4 (omega_x) are relatively
  larger than the others: v_y = 0.05 m/s is the insertion stroke; v_z = 0.02 m/s and
  omega_x = 0.5 rad/s (0.02 m/s at the tip) let the grasp correct height and pitch, the
  errors gravity sag produces; v_x, omega_y, omega_z get 5 mm/s at the tip or less. The
  paper's other sentence, that the grasp "should be very sensitive in omega_y, v_x and v_z",
  conflicts with this on either reading: if "sensitive" means "able to move readily" (large
  delta) it shares only v_z with delta_2..4, and if it means "fine, small motions only" (small
  delta) it contradicts the large delta_3. With x and y exchanged, the first reading names
  omega_x, v_y, v_z, exactly delta_4, delta_2, delta_3; we take the sentence as an x/y label
  slip and follow the explicit statement about the deltas. gamma = 0.6: the paper presents insertion as a precision-positioning task, so
  motion leads, but the collision wrenches must still be resisted.
source: "Example 3-1, (3.0-1a), (3.0-1b), Figure 7"
