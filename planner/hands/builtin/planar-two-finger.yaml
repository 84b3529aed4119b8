# The two-fingered planar hand of Figure 12 / Example 3-8 (Li, Hsu & Sastry 1987).
#
# Units are the paper's (dimensionless lengths l1 = l2 = 1, r = 1). Both fingers are 2-link
# planar chains with revolute axes along the palm's z. Finger 1's base is at (+1, 0), finger 2's
# at (-1, 0). Link angles: finger 1 has theta11 and theta11 + theta12, finger 2 has theta21 and
# theta21 - theta22 (its joint 2 turns about -z), as in (3.1-9) and (3.1-10). At the postures of
# Example 3-8 (theta12 = pi - 2 theta11, theta21 = pi - theta11, theta22 = theta12) both
# fingertips are directly above their bases at height 2 sin(theta11): they touch an object
# centred at (0, 2 sin theta11), alpha = 0, at its contacts (+-r, 0), r = 1, the grasp of (3.1-7).
#
# Fingertips are points (sphere radius 0), as in the paper; patch_radius is only used by the
# Appendix A curvature adjustment. Collision capsules have radius 0.03; the distal ones stop 0.1
# short of the point fingertip, so that a link touching the object at its end point is not a
# collision. Inertial data for the finger dynamics (4.2-2): each link has
# m = 1, its centre of mass at mid-link (h = l / 2 = 0.5) and radius of gyration d = l / sqrt(12)
# about it (a uniform slender rod: izz = m d^2 = 1/12, ixx = 0 along the rod).
name: planar-two-finger
description: >-
  Figure 12 / Example 3-8: two 2-link planar fingers, l1 = l2 = 1, bases at (+-1, 0), point
  fingertips, point contacts with friction. Links: m = 1, centre at mid-link, radius of
  gyration 1/sqrt(12) (4.2-2).
planar: true
contact_model: pcwf
mu: 0.5
mu_torsion: 0.0
fingers:
  - name: finger1
    joints:
      - name: theta11
        type: revolute
        axis: [0, 0, 1]
        origin: {xyz: [1.0, 0.0, 0.0], rpy: [0, 0, 0]}
        limits: {lower: -3.141592653589793, upper: 3.141592653589793}
        link:
          capsules: [{a: [0, 0, 0], b: [1.0, 0, 0], radius: 0.03}]
          inertial:
            mass: 1.0
            com: [0.5, 0, 0]
            inertia: {ixx: 0.0, iyy: 0.08333333333333333, izz: 0.08333333333333333}
      - name: theta12
        type: revolute
        axis: [0, 0, 1]
        origin: {xyz: [1.0, 0.0, 0.0], rpy: [0, 0, 0]}
        limits: {lower: -3.141592653589793, upper: 3.141592653589793}
        link:
          capsules: [{a: [0, 0, 0], b: [0.9, 0, 0], radius: 0.03}]
          inertial:
            mass: 1.0
            com: [0.5, 0, 0]
            inertia: {ixx: 0.0, iyy: 0.08333333333333333, izz: 0.08333333333333333}
    tip: {origin: {xyz: [1.0, 0.0, 0.0]}, shape: sphere, radius: 0.0, patch_radius: 0.05}
  - name: finger2
    joints:
      - name: theta21
        type: revolute
        axis: [0, 0, 1]
        origin: {xyz: [-1.0, 0.0, 0.0], rpy: [0, 0, 0]}
        limits: {lower: -3.141592653589793, upper: 3.141592653589793}
        link:
          capsules: [{a: [0, 0, 0], b: [1.0, 0, 0], radius: 0.03}]
          inertial:
            mass: 1.0
            com: [0.5, 0, 0]
            inertia: {ixx: 0.0, iyy: 0.08333333333333333, izz: 0.08333333333333333}
      - name: theta22
        type: revolute
        axis: [0, 0, -1]
        origin: {xyz: [1.0, 0.0, 0.0], rpy: [0, 0, 0]}
        limits: {lower: -3.141592653589793, upper: 3.141592653589793}
        link:
          capsules: [{a: [0, 0, 0], b: [0.9, 0, 0], radius: 0.03}]
          inertial:
            mass: 1.0
            com: [0.5, 0, 0]
            inertia: {ixx: 0.0, iyy: 0.08333333333333333, izz: 0.08333333333333333}
    tip: {origin: {xyz: [1.0, 0.0, 0.0]}, shape: sphere, radius: 0.0, patch_radius: 0.05}
