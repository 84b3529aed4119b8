"""The coupled joints of an MJCF hand, for :func:`planner.hands.mjcf.hand_from_mjcf`: the
file's joint equalities (MuJoCo's polynomial ``<equality><joint>``, rewritten for ``qpos``)
that are linear between two moving joints of the fingers become
:class:`~planner.hands.model.Mimic` couplings, the others stay independent joint variables,
listed (``Hand.extra["mimic"]``) and named in the hand's description as not enforced; and the
``couplings`` argument (a coupling the file states in a form that does not import, a closed
loop by ``<connect>``), checked and given to its joints.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.hands.importing import HandImportError
from planner.hands.mjcf_model import _BodyTree
from planner.hands.model import Finger, Joint, Mimic

__all__: list[str] = []


def _joint_equalities(tree: _BodyTree) -> dict[str, tuple[str | None, np.ndarray]]:
    """The active joint equalities: ``{joint1: (joint2 or None, coef (5,))}``. MuJoCo's
    ``y - y0 = sum_i a_i (x - x0)^i`` (x0, y0 the joints' ``qpos0``) rewritten for ``qpos``
    itself, ``y = sum_i coef_i x^i``."""
    model = tree.model
    out: dict[str, tuple[str | None, np.ndarray]] = {}
    kind = int(tree.mujoco.mjtEq.mjEQ_JOINT)
    joint_name = lambda j: tree.name(tree.mujoco.mjtObj.mjOBJ_JOINT, int(j))  # noqa: E731
    for e in range(model.neq):
        if int(model.eq_type[e]) != kind or not model.eq_active0[e]:
            continue
        a = np.array(model.eq_data[e][:5], float)
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        y0 = float(model.qpos0[model.jnt_qposadr[j1]])
        if j2 < 0:
            out[joint_name(j1)] = (None, np.r_[y0 + a[0], np.zeros(4)])
            continue
        x0 = float(model.qpos0[model.jnt_qposadr[j2]])
        shifted = np.polynomial.Polynomial(a)(np.polynomial.Polynomial([-x0, 1.0]))
        coef = np.zeros(5)
        coef[: len(shifted.coef)] = shifted.coef
        coef[0] += y0
        out[joint_name(j1)] = (joint_name(j2), coef)
    return out


def _with_couplings(tree: _BodyTree, fingers: list[Finger]) -> tuple[list[Finger], dict]:
    """The fingers with each linear joint equality between two moving joints of the fingers
    (one finger or two) as a :class:`~planner.hands.model.Mimic`; and the joint equalities on
    the chains that stay independent (nonlinear, to a joint off the chains or itself coupled,
    or to a constant), as ``{joint: {"joint": leader or None, "polycoef": [...]}}``."""
    equalities = _joint_equalities(tree)
    names = {j.name for f in fingers for j in f.driven_joints}
    loose: dict = {}

    def coupled(joint: Joint) -> Joint:
        leader, coef = equalities.get(joint.name, (None, None))
        if coef is None or joint.mimic is not None:  # none, or given by ``couplings``
            return joint
        if not np.any(coef[2:]) and leader in names and leader not in equalities:
            return replace(joint, mimic=Mimic(str(leader), float(coef[1]), float(coef[0])))
        loose[joint.name] = {"joint": leader, "polycoef": [float(c) for c in coef]}
        return joint

    out = [
        replace(f, joints=tuple(map(coupled, f.joints)), branches=tuple(map(coupled, f.branches)))
        for f in fingers
    ]
    return out, loose


def _loose_text(loose: dict) -> str:
    if not loose:
        return ""
    return (
        " Joint equalities imported as independent joint variables (not linear, to a joint "
        f"off the fingers or to a constant; not enforced): {', '.join(loose)}."
    )


def _check_couplings(value) -> dict[str, tuple[str, float, float]]:
    """``couplings`` as ``{joint: (leader, multiplier, offset)}`` with finite numbers."""
    out = {}
    for joint, entry in (value or {}).items():
        try:
            leader, multiplier, offset = entry
            multiplier, offset = float(multiplier), float(offset)
        except (TypeError, ValueError):
            leader = None
        if not isinstance(leader, str) or not (np.isfinite(multiplier) and np.isfinite(offset)):
            raise HandImportError(
                f"couplings[{joint!r}]: expected (leader joint, multiplier, offset), got {entry!r}"
            )
        out[str(joint)] = (leader, multiplier, offset)
    return out


def _forced(joint: Joint, couplings: dict) -> Joint:
    """The joint with the coupling ``couplings`` gives it, if any."""
    if joint.name not in couplings:
        return joint
    leader, multiplier, offset = couplings[joint.name]
    return replace(joint, mimic=Mimic(leader, multiplier, offset))
