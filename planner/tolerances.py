"""Every numerical tolerance of the package, in one place.

RANK_RTOL
    A singular value counts towards the rank when ``sigma_i > RANK_RTOL * sigma_max``
    (and ``sigma_max > ABS_ZERO``).
ABS_ZERO
    Below this a matrix norm is treated as zero.
ORTHOGONALITY_TOL
    Largest ``|cos|`` between a given tangent and the normal.
CLOSURE_MARGIN_TOL
    A force-closure margin above this value counts as closure.
HULL_PLANE_TOL
    Facet offsets within this distance of the origin count as through the origin.
"""

RANK_RTOL = 1e-9
ABS_ZERO = 1e-12
ORTHOGONALITY_TOL = 1e-6
CLOSURE_MARGIN_TOL = 1e-9
HULL_PLANE_TOL = 1e-10
