"""The hand side of a grasp: hand descriptions, built-in and imported hands, kinematics
(the fingertip Jacobians of (2.2-6), (2.2-7) and J_h of (2.2-10)), inverse kinematics and
collisions."""
