"""Coordinated control of a multifingered hand (Section 4, Appendix B of Li, Hsu & Sastry).

- :mod:`planner.control.dynamics`: finger dynamics (4.1-1), (4.1-2) by Lagrange in CasADi, and
  the planar object's Newton-Euler equations (4.0-5), (4.2-4).
- :mod:`planner.control.law`: the control law (4.1-9) and its redundant form (b-1).
- :mod:`planner.control.simulate`: hand + object under the contact constraint (4.0-2), (4.0-3).
"""
