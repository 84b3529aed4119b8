"""Every named numerical tolerance of the package, in one place; the modules that apply one
import it from here (and some re-export it under the name they documented).

Plain literals that are not tolerances (step sizes, margins, iteration counts, physical
constants) stay with their code; so does ``planner.geometry.mesh_repair.MERGE_TOL``, which is
trimesh's own merge tolerance.
"""

# --- linear algebra ----------------------------------------------------------------------------

RANK_RTOL = 1e-9
"""A singular value counts towards the rank when ``sigma_i > RANK_RTOL * sigma_max`` (and
``sigma_max > ABS_ZERO``)."""
ABS_ZERO = 1e-12
"""Below this a matrix norm is treated as zero."""
ORTHOGONALITY_TOL = 1e-6
"""Largest ``|cos|`` between a given tangent and the normal."""
HULL_PLANE_TOL = 1e-10
"""Facet offsets within this distance of the origin count as through the origin."""

# --- poses and frames ----------------------------------------------------------------------------

RIGID_TOL = 1e-6
"""How far a given pose may be from a rigid motion: ``max |R^T R - I|``, ``|det R - 1|`` and
the last row of a 4x4 pose (the hand origins of a description, the poses of an evaluation, a
drawing and an export)."""
PLANAR_TOL = 1e-9
"""Largest out-of-plane component of a planar hand's origins, axes and unit contact normals."""

# --- grasps and forces ------------------------------------------------------------------------

CLOSURE_MARGIN_TOL = 1e-9
"""A force-closure margin above this value counts as closure."""
BALANCE_RTOL = 1e-9
"""Relative residual of ``G x_p = -w`` above which a load is unbalanced."""
ZERO_FORCE_RTOL = 1e-9
"""Tangential forces below this (relative) count as zero."""
LP_TOL = 1e-10
"""HiGHS primal and dual feasibility tolerance of the force programs, in units of the largest
force."""

# --- planning ----------------------------------------------------------------------------------

IK_TOL = 1e-6
"""Fingertip-to-contact residual (m) a posture must reach."""
SELF_TOLERANCE = 5e-4
"""Two parts of the hand overlapping deeper than this (m) refuse a posture."""
TIP_TOLERANCE = 5e-4
"""A fingertip sphere deeper than this (m) in the object is a collision."""
SQUEEZE_LIMIT_TOL = 1e-9
"""rad or m a squeeze target may lie beyond a joint limit and still count as within it."""
POSTURE_LIMIT_TOL = 1e-6
"""rad or m a pre-grasp or grasp joint value may lie outside its limits (MuJoCo verification)."""

# --- meshes -------------------------------------------------------------------------------------

FLATNESS_RTOL = 1e-9
"""A mesh is flat (not a solid) when the smallest standard deviation of its vertices along any
direction is below ``FLATNESS_RTOL`` times the largest."""
DEGENERATE_MOMENT_RTOL = 1e-6
"""Principal moments closer than this times the largest are treated as equal."""
FEATURE_TOL = 1e-9
"""A barycentric coordinate below this puts the closest point on an edge (or a vertex)."""
CONVEX_VOLUME_RTOL = 0.01
"""A mesh whose volume is within this fraction of its convex hull's is treated as convex."""
