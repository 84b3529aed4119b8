r"""Contact sets from hand postures placed around the object: stage 1's second sampler.

The contact-first sampler of :mod:`planner.search` draws the contacts and leaves the
inverse kinematics to find a posture that reaches them. For a hand with long fingers
(Allegro, LEAP), most such postures touch a contact with the back of a fingertip or push a
link into the object: on YCB objects about 1 in 100 of its IK solutions survives. This
sampler goes the other way, as a hand closes on an object: it places the hand first and takes
the contacts the fingertips come to.

For each set:

1. A pool point p is drawn with probability proportional to :math:`g(\hat c)` (a-8), as the
   opposing finger's point of the contact-first sampler, with its antipode p' (the exit of
   its inward normal ray, :class:`planner.object_model.ObjectModel`); the chord p p' is the
   line the hand squeezes along.
2. A posture :math:`\theta_0 = \theta_{lo} + s(\theta_{hi} - \theta_{lo})` with a curl s
   uniform in :data:`CURLS`, and an object pose :math:`X_{PO}^0` that puts the hand's
   opposition axis (thumb to fingers, :class:`planner.search.HandGeometry`) along p -> p'
   and the fingertips' centroid at the chord's midpoint, turned about the chord by a uniform
   angle (the approach).
3. Each fingertip's contact is the pool point nearest its centre at that posture; sets with
   two fingers on one point, and chords longer than the hand's widest opposition, are
   dropped (stage 1 counts them as unreachable).

The sets then go through stage 1's checks like any other (reach, force closure with mu_e,
inverse kinematics, collisions, scores), the inverse kinematics started from the posture and
pose that made them (:func:`planner.stage1.stage1_mesh`).
"""

from __future__ import annotations

import numpy as np

from planner.hands.ik_solver import joint_limits
from planner.hands.kinematics import forward_kinematics
from planner.hands.model import Hand
from planner.object_model import ObjectModel
from planner.search import HandGeometry, weighted_choice

__all__ = ["CURLS", "posture_contact_sets"]

CURLS = (0.15, 0.7)
"""Range of the curl s of the placed postures: each joint at ``lower + s (upper - lower)``."""


def posture_contact_sets(
    model: ObjectModel,
    hand: Hand,
    geometry: HandGeometry,
    count: int,
    weights: np.ndarray,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact sets as pool indices, each with the posture and object pose that made it
    (module docstring).

    Parameters
    ----------
    model : ObjectModel
    hand : Hand
    geometry : HandGeometry
        Of ``hand`` (:func:`planner.search.hand_geometry`).
    count : int
        Sets to draw (fewer come back: points without an antipode, two fingers on one point).
    weights : ndarray, shape (N,)
        Sampling weight of each pool point (g(c_hat) with the curvature adjustment, else 1).
    rng : numpy.random.Generator

    Returns
    -------
    sets : ndarray of int, shape (S, k)
        ``sets[s, f]``: the pool point of finger f.
    q0 : ndarray, shape (S, m)
        The posture that made each set.
    X_PO0 : ndarray, shape (S, 4, 4)
        The object pose in the palm that made it.

    Draws without an antipode, with a chord longer than the hand's widest opposition (the
    largest distance of the opposing fingertip from another, ``geometry.upper``) or with two
    fingers on one point are dropped: ``count - S`` of them.
    """
    k = len(hand.fingers)
    first = weighted_choice(rng, weights, count)
    anchor = model.partner[first]
    has = anchor >= 0
    first, anchor = first[has], anchor[has]
    p, p_far = model.points[first], model.points[anchor]
    chord = p_far - p
    length = np.linalg.norm(chord, axis=1)
    spans = length <= geometry.upper[geometry.opposer].max()  # the hand can close across it
    p, p_far, chord, length = p[spans], p_far[spans], chord[spans], length[spans]
    chord /= np.maximum(length, 1e-12)[:, None]
    curl = rng.uniform(*CURLS, len(p))
    across = np.cross(chord, rng.normal(size=chord.shape))  # the approach: any perpendicular
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-12)
    lo, hi = joint_limits(hand)
    q0 = lo + curl[:, None] * (hi - lo)
    tips_P = forward_kinematics(hand, q0)[..., :3, 3]  # (S, k, 3)
    F_O = np.stack([chord, across, np.cross(chord, across)], -1)
    o, a = geometry.opposition, geometry.approach
    R = np.stack([o, a, np.cross(o, a)], -1) @ np.swapaxes(F_O, -1, -2)  # R_PO
    X = np.zeros((len(p), 4, 4))
    X[:, :3, :3], X[:, 3, 3] = R, 1.0
    X[:, :3, 3] = tips_P.mean(axis=1) - np.einsum("bij,bj->bi", R, 0.5 * (p + p_far))
    tips_O = np.einsum("bji,bkj->bki", R, tips_P - X[:, None, :3, 3])
    _, sets = model.tree.query(tips_O.reshape(-1, 3))
    sets = np.asarray(sets, dtype=int).reshape(-1, k)
    distinct = np.all(np.diff(np.sort(sets, axis=1), axis=1) > 0, axis=1)
    return sets[distinct], q0[distinct], X[distinct]
