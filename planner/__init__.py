"""Grasp planning for multifingered hands after Li, Hsu & Sastry (1987).

The core is pure numpy/scipy: grasp maps and hand Jacobians (Section 2), quality
measures and task ellipsoids (Section 3). Nothing here imports the web layer.
"""

__version__ = "0.1.0"
