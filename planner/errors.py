"""The family of the core's domain errors: everything ``planner`` raises on purpose.

Every error that ``planner`` raises deliberately, to say that a request cannot be served as
given (a bad argument, an unusable mesh, hand, task or manifest, a failed download), is a
:class:`PlannerError`. Anything else that escapes the core (a ``ValueError`` from numpy
broadcasting, a ``KeyError``, ...) is a bug: the web layer answers it with a logged 500 and
the CLI with a traceback, while a :class:`PlannerError` is the client's to fix (HTTP 4xx, a
one-line CLI message).

The members:

- :class:`InputError`: a bad argument or value (wrong shape, out of range, unknown name); the
  message names the field and says what is allowed.
- :class:`MeshError` (re-exported by :mod:`planner.geometry.mesh`) and :class:`HandError`
  (re-exported by :mod:`planner.hands.description`), here so that the modules below those two
  (the YCB fetcher, the hand catalogue) raise them without an import circle;
- the domain errors of their own modules, re-based onto the family:
  :class:`planner.tasks.TaskError`, :class:`planner.hands.importing.HandImportError`,
  :class:`planner.hands.model.CouplingError` and :class:`planner.batch.ManifestError`.

Design choice: :class:`PlannerError` is also a ``ValueError``, so code and tests written
against the older contract (``except ValueError``, ``pytest.raises(ValueError)``) keep working.
The converse does not hold: catching ``ValueError`` catches bugs too, so a boundary that maps
errors to users (the API's ``api.errors``, the CLI) must catch :class:`PlannerError`.

This module imports nothing from ``planner``, so every module of the core can use it.
"""

from __future__ import annotations

__all__ = ["HandError", "InputError", "MeshError", "PlannerError"]


class PlannerError(ValueError):
    """A domain error of the planner: the request cannot be served as given.

    The message is meant for the user: it names the source or the field and says what is
    wrong and what is allowed. A subclass of ``ValueError`` for compatibility (see the module
    docstring).
    """


class InputError(PlannerError):
    """A bad argument or value: wrong type or shape, out of range, an unknown name, or a
    combination of options that does not go together."""


class MeshError(PlannerError):
    """A mesh that cannot be used, or a bad request to load one.

    The message names the source and says what is wrong and what is allowed. Defined here, not
    in :mod:`planner.geometry.mesh` (which re-exports it), so that the YCB fetcher
    :mod:`planner.geometry.ycb` raises it without importing the mesh loader that imports it.
    """


class HandError(PlannerError):
    """A hand description that cannot be used; the message names the file and the field.

    Defined here (re-exported by :mod:`planner.hands.description`) so that
    :mod:`planner.hands.catalogue` raises it without importing the description module that
    imports the catalogue."""
