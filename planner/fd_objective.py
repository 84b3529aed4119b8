"""Stage 2's objective without a lifted form: the numpy PM of stage 1 inside a
:class:`casadi.Callback`, its gradient by batched central differences (IPOPT then uses a
limited-memory Hessian). :mod:`planner.optimize` uses it with ``derivatives="finite
differences"`` and wherever PM has no lifted form (:mod:`planner.lifted`): the ``epsilon``
measure, planar hands, J_h not onto, a degenerate start.

The geometry vector g is (X_PO rows 1-3 (12), q (m), points (3k), normals (3k)); PM of it is
:func:`planner.grasp_scores.grasp_measures` of G (2.2-4) and J_h (2.2-10) at that geometry,
with the stage-1 grasp's mu_e.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from planner.grasp_scores import grasp_matrices, grasp_measures
from planner.problem import Grasp, Problem

__all__ = ["FD_STEP", "PMCallback", "Values", "pm_values"]

Values = Callable[[np.ndarray], np.ndarray]
"""Batched -PM of geometry vectors (B, size) -> (B,) (:func:`pm_values`)."""

FD_STEP = 1e-6
"""Relative central-difference step of the objective's gradient."""


class PMCallback(ca.Callback):
    """-PM of the geometry vector g = (X_PO rows 1-3 (12), q (m), points (3k), normals (3k))."""

    def __init__(self, name: str, size: int, values: Values, opts: dict | None = None):
        ca.Callback.__init__(self)
        self._size, self._values = size, values
        self._jacobian: _Gradient | None = None
        self.construct(name, {} if opts is None else opts)

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._size, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[float]:
        return [float(self._values(np.asarray(arg[0]).reshape(1, -1))[0])]

    def has_jacobian(self, *args: Any) -> bool:
        return True

    def get_jacobian(
        self, name: str, inames: Any, onames: Any, opts: Mapping[str, Any]
    ) -> _Gradient:
        self._jacobian = _Gradient(name, self._size, self._values, opts)
        return self._jacobian


class _Gradient(ca.Callback):
    def __init__(self, name: str, size: int, values: Values, opts: Mapping[str, Any]):
        ca.Callback.__init__(self)
        self._size, self._values = size, values
        self.construct(name, opts)

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._size, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, self._size)

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        x = np.asarray(arg[0]).ravel()
        h = FD_STEP * np.maximum(1.0, np.abs(x))
        E = np.diag(h)
        f = self._values(np.vstack([x + E, x - E]))
        n = len(x)
        return [ca.DM((f[:n] - f[n:]) / (2 * h)).T]


def pm_values(problem: Problem, grasp: Grasp) -> tuple[Values, int]:
    """Batched -PM of geometry vectors (B, size) -> (B,)."""
    hand = problem.hand
    k, m = len(hand.fingers), hand.dof
    mu = np.broadcast_to(grasp.mu_e, (1, k))
    mu_t = mu / max(problem.mu0, 1e-300) * problem.mu_torsion0
    measure = problem.options.measure

    def values(g: np.ndarray) -> np.ndarray:
        B = len(g)
        X = np.zeros((B, 4, 4))
        X[:, :3, :] = g[:, :12].reshape(B, 3, 4)
        X[:, 3, 3] = 1.0
        q = g[:, 12 : 12 + m]
        points = g[:, 12 + m : 12 + m + 3 * k].reshape(B, k, 3)
        normals = g[:, 12 + m + 3 * k :].reshape(B, k, 3)
        G, J_h, W, _ = grasp_matrices(
            hand,
            q,
            X,
            points,
            normals,
            problem.contact_model,
            np.repeat(mu, B, 0),
            np.repeat(mu_t, B, 0),
            problem.options.cone_edges,
            problem.torque_scale,
        )
        eps = None if measure == "epsilon" else np.zeros(B)
        out = grasp_measures(G, J_h, W, problem.ellipsoids, problem.measure, problem.gamma, eps)
        return -out["pm"]

    return values, 12 + m + 6 * k
