"""The built-in hands."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from api.errors import NotFound
from api.models import HandList, HandSummary, Problem
from planner.hands.description import builtin_hands, hand_summary, load_hand

router = APIRouter(prefix="/hands", tags=["hands"])


@router.get("", operation_id="list_hands", summary="names of the built-in hands")
def list_hands() -> HandList:
    return HandList(hands=builtin_hands())


@router.get(
    "/{hand_id}",
    operation_id="get_hand",
    summary="one built-in hand",
    responses={404: {"model": Problem}},
)
def get_hand(hand_id: Annotated[str, Path(max_length=100)]) -> HandSummary:
    # only built-in names reach load_hand: it would otherwise read a file path
    if hand_id not in builtin_hands():
        raise NotFound(f"unknown hand {hand_id!r}; built-in: {', '.join(builtin_hands())}")
    return HandSummary(**hand_summary(load_hand(hand_id)))
