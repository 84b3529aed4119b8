"""The HTTP service (FastAPI). Not built yet: it arrives with issue 6 and will stay a thin
layer over :mod:`planner`, which never imports it."""
