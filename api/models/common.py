"""What every group of models shares: RFC 9457 problem details (the body of every error
answer) and the vector and matrix types of points, normals, poses and maps."""

from __future__ import annotations

from pydantic import BaseModel

__all__ = ["Problem"]


Vector = list[float]
Matrix = list[list[float]]


class Problem(BaseModel):
    """RFC 9457 problem details (``application/problem+json``)."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str
