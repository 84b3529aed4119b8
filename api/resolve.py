"""References in requests -> planner objects, shared by the routers (lookups only): a hand
named in a plan (``POST /v1/plans``) or in an evaluation's posture (``POST /v1/evaluations``).
"""

from __future__ import annotations

from typing import Any

from api.routers.hands import description_hand
from api.store import Store
from planner.hands.description import HandError, builtin_hands, hand_from_dict, load_hand
from planner.hands.model import Hand

__all__ = ["resolve_hand"]


def resolve_hand(store: Store, reference: str | dict[str, Any], label: str = "hand") -> Hand:
    """A built-in hand by name, an uploaded hand by id, or an inline description (never one
    that imports a file); errors start with ``label``, the request field."""
    if isinstance(reference, dict):
        return description_hand(reference, label)[0]
    if reference in builtin_hands():
        return load_hand(reference)
    description = store.get_hand_description(reference)
    if description is None:
        raise HandError(
            f"{label}: unknown hand {reference!r}; built-in: {', '.join(builtin_hands())}; "
            "GET /v1/hands lists the uploaded ones"
        )
    return hand_from_dict(description, f"hand {reference}")
