r"""Grasp forces (Section 2.2; docs/architecture.md#the-data-flow-of-a-plan): contact forces that
hold a load with friction margin, the joint torques that produce them, and position targets for
servo hands.

Physical model
--------------
A position-controlled hand holds the object with a *squeeze*: one internal force
:math:`x_0 \in \eta(G)`, :math:`G x_0 = 0` (Section 2.2). Under a load wrench :math:`w`
applied to the object (its weight, a task wrench), the contacts take in addition the
least-norm particular solution

.. math:: x_p(w) = -G^+ w, \qquad G^+ = G^T (G G^T)^{-1}

(docs/errata.md, erratum 6; the Moore-Penrose inverse when G is not onto), which is how contacts
of equal stiffness share a load. The contact forces are :math:`x(w) = x_0 + x_p(w)` and
:math:`G x(w) = -w` (2.2-15): the contacts balance the load. The joints supply
:math:`\tau = J_h^T x` (2.2-14).

The squeeze is one linear program over all loads :math:`w_l` at once: with
:math:`x_0 = N y` (N an orthonormal basis of :math:`\eta(G)`)

.. math:: \min_{y, t}\ t \quad \text{s.t.}\quad
          A_i (N y + x_p(w_l))_i \le 0,\quad
          (N y + x_p(w_l))_{i,n} \ge f_{\min},\quad
          (N y + x_p(w_l))_{i,n} \le t \qquad \forall\, l, i,

where :math:`A_i` is the facet form (:func:`cone_facets`) of contact i's linearised cone
narrowed to ``safety * mu`` (``safety * mu_torsion`` for the torsion of a soft finger):
every force keeps a friction margin, presses with at least :math:`f_{\min}`, and the
largest normal force, the squeeze, is as small as possible. It is solved by HiGHS
(``scipy.optimize.linprog(method="highs")``).

Sign conventions
----------------
``x`` is the force the fingers exert on the object in contact coordinates (per contact:
normal, tangent x, tangent y, torsion; :mod:`planner.contacts`); a positive normal pushes
into the object (the contact frame's z axis is the inward normal). A position actuator
with stiffness :math:`k_p` and target :math:`q + \tau / k_p` exerts :math:`\tau`; since
:math:`x^T J_h K_p^{-1} J_h^T x \ge 0` the commanded motion :math:`J_h(q_d - q)` drives the
fingertips into the object along the forces (:func:`squeeze_targets`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial

import numpy as np
from scipy.linalg import block_diag
from scipy.optimize import linprog

from planner.contacts import ContactModel, contact_model, force_dimension
from planner.errors import InputError
from planner.grasp import internal_force_basis, joint_torques
from planner.serialize import jsonable
from planner.tolerances import BALANCE_RTOL, LP_TOL, RANK_RTOL, ZERO_FORCE_RTOL

__all__ = [
    "LOAD_DIRECTIONS",
    "GraspForces",
    "cone_facets",
    "effort_violation",
    "ellipsoid_loads",
    "grasp_forces",
    "squeeze_targets",
    "weight_loads",
]

LOAD_DIRECTIONS = ("-x", "+x", "-y", "+y", "-z", "+z")

_MIN_NORMAL_FRACTION = 0.05  # default f_min: this fraction of the largest load per contact
_BISECTIONS = 12  # needed_safety is found to (1 - safety) / 2**12


def _finite_array(value, name: str, ndim: int | None = None) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers, got {value!r}") from None
    if ndim is not None and a.ndim != ndim:
        raise InputError(f"{name}: expected a {ndim}-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: values must be finite (no NaN or infinity)")
    return a


def _positive(value, name: str, *, allow_inf: bool = False) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {value!r}") from None
    if np.any(np.isnan(a)) or np.any(a <= 0) or (not allow_inf and np.any(np.isinf(a))):
        kind = "positive (inf allowed)" if allow_inf else "finite and positive"
        raise InputError(f"{name}: must be {kind}, got {value!r}")
    return a


def weight_loads(mass: float, g: float = 9.81, planar: bool = False) -> np.ndarray:
    """Weight loads: a force of ``mass * g`` along each direction of the object frame.

    Parameters
    ----------
    mass : float
        The object's mass, kg, > 0.
    g : float
        Gravitational acceleration, m/s^2, > 0.
    planar : bool
        Planar wrenches ``(f_x, f_y, m_z)`` and the four directions ``-x, +x, -y, +y``.

    Returns
    -------
    loads : ndarray, shape (6, 6) or planar (4, 3)
        Row l is the wrench ``(f, m)`` of the weight acting at the centre of mass (no
        moment) when gravity points along ``LOAD_DIRECTIONS[l]``.
    """
    weight = float(_positive(mass, "mass")) * float(_positive(g, "g"))
    d, axes = (3, 2) if planar else (6, 3)
    loads = np.zeros((2 * axes, d))
    for axis in range(axes):
        loads[2 * axis, axis], loads[2 * axis + 1, axis] = -weight, weight
    return loads


def ellipsoid_loads(D_A: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
    r"""Loads whose balancing wrenches are the extreme points of a task wrench ellipsoid.

    The task ellipsoid :math:`A = \{c + D_A u : |u| \le 1\}` (Definition 3-6,
    :meth:`planner.tasks.Task.wrench_shape`) holds the wrenches the grasp must *apply*,
    ``G x``. A load is the wrench applied to the object, ``G x = -w``, so the loads are
    :math:`w = -(c \mp D_A e_i)`.

    Parameters
    ----------
    D_A : array_like, shape (d, d)
        Shape matrix of the ellipsoid, d = 6 (spatial) or 3 (planar).
    c : array_like, shape (d,), optional
        Its centre (for instance the weight term of :meth:`planner.tasks.Task.wrench_centre`);
        default 0.

    Returns
    -------
    loads : ndarray, shape (2d, d)
        ``loads[2i] = -(c - D_A e_i)`` and ``loads[2i + 1] = -(c + D_A e_i)``.
    """
    D_A = _finite_array(D_A, "D_A", ndim=2)
    d = D_A.shape[0]
    if D_A.shape != (d, d) or d not in (3, 6):
        raise InputError(f"D_A: expected shape (6, 6) or planar (3, 3), got {D_A.shape}")
    c = np.zeros(d) if c is None else _finite_array(c, "c")
    if c.shape != (d,):
        raise InputError(f"c: expected shape ({d},) to match D_A {D_A.shape}, got {c.shape}")
    axes = np.stack([-D_A.T, D_A.T], axis=1).reshape(2 * d, d)  # rows -D_A e_i, +D_A e_i
    return -(c + axes)


def cone_facets(
    model: str | ContactModel,
    mu: float = 0.0,
    mu_torsion: float = 0.0,
    edges: int = 8,
    *,
    planar: bool = False,
) -> np.ndarray:
    r"""Half-space form of the linearised force domain spanned by ``cone_edges``.

    The edges :math:`(1, \mu\cos a_j, \mu\sin a_j)`, :math:`a_j = 2\pi j/m`, cut the plane
    :math:`f_n = 1` in a regular m-gon of circumradius :math:`\mu`; its sides have outward
    normals at :math:`b_j = (2j + 1)\pi/m` and lie at distance :math:`\mu\cos(\pi/m)` from
    the centre. Hence :math:`x_i` is a nonnegative combination of the edges iff
    :math:`f_n \ge 0` and :math:`\cos b_j f_x + \sin b_j f_y \le \mu\cos(\pi/m) f_n` for every
    j. A soft finger adds :math:`|f_\tau| \le \mu_t f_n` (its edges pair each Coulomb edge
    with torsion :math:`\pm\mu_t`); a planar cone is :math:`|f_t| \le \mu f_n`; a
    frictionless one :math:`f_n \ge 0`.

    Parameters
    ----------
    model : {"frictionless", "pcwf", "soft"}
    mu, mu_torsion : float
        Coulomb and torsional coefficients, >= 0.
    edges : int
        ``m``, edges of the spatial Coulomb pyramid, >= 3.
    planar : bool

    Returns
    -------
    A : ndarray, shape (r_i, n_i)
        ``x_i`` lies in the cone iff ``A @ x_i <= 0``. Row 0 is ``-f_n``.
    """
    model = contact_model(model)
    n_i = force_dimension(model, planar)
    for value, name in ((mu, "mu"), (mu_torsion, "mu_torsion")):
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"{name}: must be a finite number >= 0, got {value!r}")
    if isinstance(edges, bool) or int(edges) != edges or edges < 3:
        raise InputError(f"edges: must be an integer >= 3, got {edges!r}")
    if model is ContactModel.FRICTIONLESS:
        return -np.ones((1, 1))
    if planar:
        return np.array([[-1.0, 0.0], [-mu, 1.0], [-mu, -1.0]])
    b = (2 * np.arange(edges) + 1) * np.pi / edges
    friction = np.column_stack([np.full(edges, -mu * np.cos(np.pi / edges)), np.cos(b), np.sin(b)])
    rows = [-np.eye(n_i)[:1], np.pad(friction, ((0, 0), (0, n_i - 3)))]
    if model is ContactModel.SOFT:
        rows.append(np.array([[-mu_torsion, 0, 0, 1.0], [-mu_torsion, 0, 0, -1.0]]))
    return np.vstack(rows)


@dataclass(frozen=True)
class GraspForces:
    """The result of :func:`grasp_forces`. ``L`` loads, ``n`` contact force coordinates,
    ``m`` joints.

    Attributes
    ----------
    feasible : bool
        Whether a squeeze holds every load inside the narrowed cones.
    reason : str or None
        Why not, when ``feasible`` is False.
    loads : ndarray, shape (L, d)
        The load wrenches applied to the object.
    squeeze : ndarray, shape (n,)
        The internal force :math:`x_0`, ``G x0 = 0`` (zero when infeasible).
    forces : ndarray, shape (L, n)
        ``x0 + x_p(w_l)``; ``G forces[l] = -loads[l]`` (2.2-15) whenever G can balance the load.
    torques : ndarray, shape (L, m)
        ``J_h^T forces[l]`` (2.2-14).
    squeeze_torques : ndarray, shape (m,)
        ``J_h^T x0``, the torques of the squeeze alone.
    cone_margin : ndarray, shape (L,)
        Per load, the smallest over contacts of ``1 - |f_t| / (mu f_n)`` (soft fingers: also
        ``1 - |f_tau| / (mu_t f_n)``), with the exact, un-narrowed cone: 1 - ``safety`` or more
        when feasible, negative when a contact slips, ``-inf`` when one does not press.
    max_normal : float
        The largest normal force over all loads and contacts, N.
    safety : float
        The cones were narrowed to ``safety * mu``.
    min_normal : float
        The least normal force each contact had to keep, N.
    needed_safety : float or None
        When infeasible: the least safety factor in ``(safety, 1]`` (to within
        ``(1 - safety) / 4096``, rounded up) at which the loads can be held, i.e. the largest
        attainable margin is ``1 - needed_safety``. None when feasible, when even the full
        cones (safety 1) cannot hold the loads, or when friction plays no part (an unbalanced
        load, frictionless or mu = 0 contacts).
    """

    feasible: bool
    reason: str | None
    loads: np.ndarray
    squeeze: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    squeeze_torques: np.ndarray
    cone_margin: np.ndarray
    max_normal: float
    safety: float
    min_normal: float
    needed_safety: float | None = None

    def to_dict(self) -> dict:
        """The result as plain JSON types (lists, floats, None for non-finite values)."""
        return jsonable(asdict(self))


def _coefficients(value, name: str, k: int) -> np.ndarray:
    a = _finite_array(value, name)
    if a.ndim > 1 or a.size not in (1, k):
        raise InputError(
            f"{name}: expected a number or shape ({k},) (one per contact), got {a.shape}"
        )
    if np.any(a < 0):
        raise InputError(f"{name}: coefficients must be >= 0, got {a.tolist()}")
    return np.broadcast_to(a, (k,)).copy()


def _facets(model, mu, mu_torsion, edges, planar) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal facet matrix of all contacts, (R, n), and the (R,) mask of the rows
    ``-f_n <= 0`` (row 0 of each contact's block)."""
    blocks = [
        cone_facets(model, m, t, edges, planar=planar) for m, t in zip(mu, mu_torsion, strict=True)
    ]
    return block_diag(*blocks), np.arange(sum(map(len, blocks))) % len(blocks[0]) == 0


def _squeeze(A, normal_rows, S, N, x_p, min_normal) -> np.ndarray | None:
    """The internal force ``N y`` of the squeeze LP (module docstring), or None if infeasible.

    A (R, n) facets, ``normal_rows`` (R,) bool marking the ``-f_n <= 0`` rows, S (k, n)
    selects normals, N (n, r), x_p (L, n); all in units of the largest force.
    """
    L, r = x_p.shape[0], N.shape[1]
    b = np.where(normal_rows, -min_normal, 0.0)
    cone_rows = np.hstack([A @ N, np.zeros((A.shape[0], 1))])
    top_rows = np.hstack([S @ N, -np.ones((S.shape[0], 1))])
    A_ub = np.vstack([cone_rows] * L + [top_rows] * L)
    b_ub = np.concatenate([b - A @ p for p in x_p] + [-S @ p for p in x_p])
    c = np.r_[np.zeros(r), 1.0]
    tight = {"primal_feasibility_tolerance": LP_TOL, "dual_feasibility_tolerance": LP_TOL}
    for options in (tight, {}):  # HiGHS's defaults when the tight tolerances stall it
        # scipy-stubs types options as its private TypedDict of HiGHS options, not a dict
        result = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=(None, None), method="highs",  # type: ignore[call-overload]
                         options=options)  # fmt: skip
        if result.status in (0, 2):
            break
    if result.status != 0:  # infeasible, or the solver could not decide: no squeeze found
        return None
    return N @ result.x[:r]


def _cone_margin(forces, model, mu, mu_torsion, n_i) -> np.ndarray:
    """(L,) smallest attained margin over contacts, see :class:`GraspForces`."""
    x = forces.reshape(forces.shape[0], -1, n_i)  # (L, k, n_i)
    normal = x[..., 0]
    tol = ZERO_FORCE_RTOL * max(np.abs(forces).max(initial=0.0), 1e-300)

    def margin(part, coefficient):
        capacity = coefficient * normal
        safe = np.where(capacity > 0, capacity, 1.0)
        ratio = np.where(capacity > 0, part / safe, np.where(part <= tol, 0.0, np.inf))
        return 1.0 - ratio

    m = np.ones_like(normal)
    if model is not ContactModel.FRICTIONLESS:
        m = margin(np.linalg.norm(x[..., 1:3], axis=-1), mu)
    if model is ContactModel.SOFT:
        m = np.minimum(m, margin(np.abs(x[..., 3]), mu_torsion))
    m = np.where(normal > 0, m, -np.inf)
    return m.min(axis=1)


def grasp_forces(
    G: np.ndarray,
    J_h: np.ndarray,
    mu: np.ndarray | float,
    mu_torsion: np.ndarray | float,
    model: str | ContactModel,
    loads: np.ndarray,
    *,
    edges: int = 8,
    safety: float = 0.8,
    min_normal: float | None = None,
    planar: bool | None = None,
) -> GraspForces:
    r"""The least squeeze that holds every load with friction margin (module docstring).

    Parameters
    ----------
    G : array_like, shape (d, n)
        Grasp map (2.2-4), d = 6 or planar 3, ``n = k n_i``.
    J_h : array_like, shape (n, m)
        Hand Jacobian (2.2-10).
    mu, mu_torsion : float or array_like, shape (k,)
        Per-contact Coulomb and torsional coefficients, >= 0: the curvature-narrowed
        :math:`\mu_e` of Appendix A (a-9). ``mu_torsion`` is used by soft fingers only.
    model : {"frictionless", "pcwf", "soft"}
    loads : array_like, shape (L, d)
        Wrenches applied to the object (:func:`weight_loads`, :func:`ellipsoid_loads`).
    edges : int
        Edges of the linearised spatial Coulomb cone, >= 3.
    safety : float
        ``0 < safety <= 1``: each force must lie in the cone of ``safety * mu`` (and
        ``safety * mu_torsion``).
    min_normal : float, optional
        Least normal force per contact, N, >= 0. Default ``0.05 * F / k`` with F the largest
        force part ``|f|`` of the loads (for pure-moment loads, the largest
        ``|x_p(w_l)|``).
    planar : bool, optional
        Default: ``d == 3``.

    Returns
    -------
    GraspForces
        Infeasible loads are reported (``feasible`` False, ``reason``), not raised; the
        forces are then the particular solutions alone.
    """
    G, planar, model, n_i = _grasp_map(G, planar, model)
    d, n = G.shape
    k = n // n_i
    J_h = _hand_jacobian(J_h, n)
    mu, mu_torsion = _coefficients(mu, "mu", k), _coefficients(mu_torsion, "mu_torsion", k)
    loads = _load_array(loads, d)
    if isinstance(edges, bool) or int(edges) != edges or edges < 3:
        raise InputError(f"edges: must be an integer >= 3, got {edges!r}")
    safety = float(safety)
    if not 0 < safety <= 1:
        raise InputError(f"safety: must satisfy 0 < safety <= 1, got {safety}")

    x_p = -loads @ np.linalg.pinv(G, rcond=RANK_RTOL).T  # (L, n): -G^+ w_l
    min_normal = _min_normal(min_normal, loads, x_p, k, d)
    unbalanced = _unbalanced(G, loads, x_p)
    result = partial(_result, loads, x_p, J_h, model, mu, mu_torsion, n_i, safety, min_normal)
    if np.any(unbalanced):
        bad = np.flatnonzero(unbalanced).tolist()
        return result(
            np.zeros(n),
            False,
            f"loads {bad} lie outside the range of G: no contact forces balance them "
            "(the grasp is not stable, Prop. 2.4 (i))",
        )

    solve = _squeeze_solver(G, n_i, model, mu, mu_torsion, edges, planar, x_p, min_normal)
    squeeze = solve(safety)
    if squeeze is not None:
        return result(squeeze, True, None)
    needed = _needed_safety(solve, model, mu, safety)
    hint = "" if needed is None else f"; safety {needed:.4g} would do"
    return result(
        np.zeros(n),
        False,
        f"no internal force keeps every contact inside its friction cone narrowed to "
        f"{safety:g} mu with normal force >= {min_normal:.3g} N under all {len(loads)} "
        f"loads{hint}",
        needed,
    )


def _grasp_map(G, planar: bool | None, model) -> tuple[np.ndarray, bool, ContactModel, int]:
    """The grasp map as a checked (d, n) array, whether it is planar (default ``d == 3``), the
    contact model and its force dimension n_i."""
    G = _finite_array(G, "G", ndim=2)
    d, n = G.shape
    if d not in (3, 6) or n == 0:
        raise InputError(f"G: expected shape (6, n) or planar (3, n) with n >= 1, got {G.shape}")
    if planar is None:
        planar = d == 3
    if bool(planar) != (d == 3):
        raise InputError(f"planar: {planar} does not match G with {d} rows (3 means planar)")
    model = contact_model(model)
    n_i = force_dimension(model, planar)
    if n % n_i:
        raise InputError(f"G: {n} columns is not a multiple of n_i = {n_i} for {model.value!r}")
    return G, planar, model, n_i


def _hand_jacobian(J_h, n: int) -> np.ndarray:
    """The hand Jacobian as a checked (n, m) array, m >= 1."""
    J_h = _finite_array(J_h, "J_h", ndim=2)
    if J_h.shape[0] != n or J_h.shape[1] == 0:
        raise InputError(f"J_h: expected shape ({n}, m) with m >= 1 to match G, got {J_h.shape}")
    return J_h


def _load_array(loads, d: int) -> np.ndarray:
    """The loads as a checked (L, d) array, L >= 1."""
    loads = _finite_array(loads, "loads", ndim=2)
    if loads.shape[1] != d or loads.shape[0] == 0:
        raise InputError(f"loads: expected shape (L, {d}) with L >= 1, got {loads.shape}")
    return loads


def _unbalanced(G: np.ndarray, loads: np.ndarray, x_p: np.ndarray) -> np.ndarray:
    """(L,) bool: the loads outside the range of G, which their ``x_p`` do not balance."""
    residual = np.linalg.norm(x_p @ G.T + loads, axis=1)
    return residual > BALANCE_RTOL * np.abs(loads).max()


def _result(
    loads, x_p, J_h, model, mu, mu_torsion, n_i, safety, min_normal,
    squeeze, feasible, reason, needed_safety=None,
) -> GraspForces:  # fmt: skip
    """The :class:`GraspForces` of a squeeze (n,) added to the particular solutions x_p (L, n)."""
    forces = squeeze + x_p
    return GraspForces(
        feasible=feasible,
        reason=reason,
        loads=loads,
        squeeze=squeeze,
        forces=forces,
        torques=joint_torques(J_h, forces),
        squeeze_torques=joint_torques(J_h, squeeze),
        cone_margin=_cone_margin(forces, model, mu, mu_torsion, n_i),
        max_normal=float(forces[:, ::n_i].max()),
        safety=safety,
        min_normal=min_normal,
        needed_safety=needed_safety,
    )


def _squeeze_solver(
    G, n_i, model, mu, mu_torsion, edges, planar, x_p, min_normal
) -> Callable[[float], np.ndarray | None]:
    """The squeeze (n,) of the LP as a function of the safety factor s, None where it is
    infeasible; the LP is solved in units of the largest force."""
    n = G.shape[1]
    unit = max(np.abs(x_p).max(), min_normal)
    N = internal_force_basis(G)
    S = np.eye(n)[::n_i]

    def solve(s: float) -> np.ndarray | None:
        A, normal_rows = _facets(model, s * mu, s * mu_torsion, edges, planar)
        y = _squeeze(A, normal_rows, S, N, x_p / unit, min_normal / unit)
        return None if y is None else y * unit

    return solve


def _needed_safety(solve, model, mu, safety: float) -> float | None:
    """The least feasible safety factor (:func:`_least_feasible`) when a wider cone can help
    (some friction, ``safety < 1``), else None."""
    if model is not ContactModel.FRICTIONLESS and np.any(mu > 0) and safety < 1:
        return _least_feasible(solve, safety)
    return None


def _min_normal(value, loads, x_p, k, d) -> float:
    if value is not None:
        value = float(value)
        if not np.isfinite(value) or value < 0:
            raise InputError(f"min_normal: must be a finite number >= 0 (N), got {value}")
        return value
    force = np.linalg.norm(loads[:, : 2 if d == 3 else 3], axis=1).max()
    if force == 0:
        force = np.linalg.norm(x_p, axis=1).max()
    if force == 0:
        raise InputError("min_normal: cannot be derived from all-zero loads; pass min_normal > 0")
    return _MIN_NORMAL_FRACTION * float(force) / k


def _least_feasible(solve, safety: float) -> float | None:
    """The least feasible safety factor in ``(safety, 1]``, None if 1 is infeasible.

    Bisection: feasibility is monotone in the factor, since narrower cones are nested.
    """
    if solve(1.0) is None:
        return None
    lo, hi = safety, 1.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if solve(mid) is not None else (mid, hi)
    return hi


def effort_violation(torques: np.ndarray, effort: np.ndarray | float) -> np.ndarray | float:
    """How far joint torques exceed the hand's effort limits.

    Parameters
    ----------
    torques : array_like, shape (..., m)
        Joint torques, for instance ``GraspForces.torques`` (L, m).
    effort : float or array_like, shape (m,)
        Largest torque (N m) or force (N) of each actuator, > 0; ``inf`` when unlimited.

    Returns
    -------
    violation : ndarray, shape (...), or float for a single torque vector
        ``max_j |tau_j| / effort_j - 1`` clipped at 0: 0 when within the limits, 0.5 when
        some joint needs 150 % of its effort.
    """
    torques = _finite_array(torques, "torques")
    if torques.ndim == 0:
        raise InputError("torques: expected shape (..., m), got a scalar")
    effort = _positive(effort, "effort", allow_inf=True)
    if effort.ndim > 1 or effort.size not in (1, torques.shape[-1]):
        raise InputError(
            f"effort: expected a number or shape ({torques.shape[-1]},), got {effort.shape}"
        )
    violation = np.maximum((np.abs(torques) / effort).max(axis=-1) - 1.0, 0.0)
    return float(violation) if violation.ndim == 0 else violation


def squeeze_targets(q: np.ndarray, torques: np.ndarray, kp: np.ndarray | float) -> np.ndarray:
    r"""Joint targets of position actuators that produce ``torques`` at posture ``q``.

    A position actuator exerts :math:`k_p (q_d - q)`; the target :math:`q_d = q + \tau/k_p`
    exerts :math:`\tau`. With :math:`\tau = J_h^T x` the commanded displacement moves the
    contacts by :math:`J_h K_p^{-1} J_h^T x`, which has a nonnegative inner product with x:
    the fingertips are driven into the object.

    Parameters
    ----------
    q : array_like, shape (m,)
        Joint positions.
    torques : array_like, shape (..., m)
        Joint torques, e.g. ``GraspForces.torques`` or ``squeeze_torques``.
    kp : float or array_like, shape (m,)
        Actuator stiffnesses, > 0 (N m / rad or N / m).

    Returns
    -------
    q_d : ndarray, shape (..., m)
    """
    q = _finite_array(q, "q", ndim=1)
    torques = _finite_array(torques, "torques")
    if torques.ndim == 0 or torques.shape[-1] != q.shape[0]:
        raise InputError(
            f"torques: expected shape (..., {q.shape[0]}) to match q, got {torques.shape}"
        )
    kp = _positive(kp, "kp")
    if kp.ndim > 1 or kp.size not in (1, q.shape[0]):
        raise InputError(f"kp: expected a number or shape ({q.shape[0]},), got {kp.shape}")
    return q + torques / kp
