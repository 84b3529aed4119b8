"""The options models of a plan request and of a job item, built from the planner's one
option table (``planner.options.option_specs``): the same names, defaults, choices and help
text, bounded by the service's own maxima (:data:`SERVICE_MAXIMA`) where it has them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model

from planner.options import OptionSpec, option_specs

__all__ = ["JobOptionsModel", "PlanOptionsModel"]


MAX_PLAN_CONE_EDGES = 64
"""Edges of a linearised cone at most in a plan (every candidate solves LPs of that size)."""
MAX_PLAN_REFINE = 16
MAX_PLAN_TOP_K = 50
MAX_JOB_POOL_SIZE = 16384
"""Surface points sampled per object in a job item at most (``options.pool_size``)."""


SERVICE_MAXIMA = {
    "refine": MAX_PLAN_REFINE,
    "top_k": MAX_PLAN_TOP_K,
    "cone_edges": MAX_PLAN_CONE_EDGES,
    "seed": 2**63 - 1,
    "pool_size": MAX_JOB_POOL_SIZE,
}
"""The service's own upper bounds of options, tighter than the planner's (or where it has none)."""


def _option_annotation(spec: OptionSpec) -> Any:
    """The pydantic type of an option of the table: its type or its choices, or None. A
    free-form string option (``fingers``) of another type is refused with what it allows
    (its help), not only "a valid string"."""
    kind = Literal[spec.choices] if spec.choices is not None else spec.type
    if spec.type is str and spec.choices is None:
        kind = Annotated[str, BeforeValidator(_string_option(spec))]
    return kind | None if spec.nullable else kind


_JSON_KINDS = {bool: "a boolean", int: "an integer", float: "a number", list: "a list",
               dict: "an object", type(None): "null"}  # fmt: skip


def _string_option(spec: OptionSpec) -> Any:
    def check(value: Any) -> Any:
        if not isinstance(value, str) and not (value is None and spec.nullable):
            kind = _JSON_KINDS.get(type(value), type(value).__name__)
            raise ValueError(f"expected a string ({spec.help}), got {kind}")
        return value

    return check


OPTION_EXAMPLES: dict[str, list[str]] = {
    "verify": ["dexgraspbench", "strict", "strict+dexgraspbench,dexgraspbench"],
    "fingers": ["all", "auto"],
}
"""Values of the free-text options shown in the schema (and offered by the web page)."""


def _option_field(spec: OptionSpec) -> Any:
    """The pydantic ``Field`` of an option: its default, bounds (the service's maximum where
    it has one, :data:`SERVICE_MAXIMA`) and help text as the description."""
    bounds: dict[str, Any] = {}  # gt or ge, le: Field's keywords
    if spec.minimum is not None:
        bounds["gt" if spec.exclusive_minimum else "ge"] = spec.minimum
    maximum = SERVICE_MAXIMA.get(spec.name, spec.maximum)
    if maximum is not None:
        bounds["le"] = maximum
    examples = OPTION_EXAMPLES.get(spec.name)
    return Field(spec.default, description=spec.help, examples=examples, **bounds)


def options_model(name: str, doc: str, leave_out: tuple[str, ...]) -> type[BaseModel]:
    """A model of the options of ``planner.options.option_specs()`` but ``leave_out``, in the
    table's order, unknown fields refused.

    Parameters
    ----------
    name, doc : str
        The model's name (its OpenAPI schema's) and docstring.
    leave_out : tuple of str
        Options the model does not take.

    Returns
    -------
    type of BaseModel
    """
    specs = [spec for spec in option_specs() if spec.name not in leave_out]
    # Any: to mypy, **fields could also fill create_model's __config__ or __doc__
    fields: dict[str, Any] = {
        spec.name: (_option_annotation(spec), _option_field(spec)) for spec in specs
    }
    return create_model(
        name,
        __config__=ConfigDict(extra="forbid", strict=True),
        __doc__=doc,
        __module__=__name__,
        **fields,
    )


JOB_ONLY_OPTIONS = ("pool_size",)
"""Options a job item takes and a single plan request does not."""
if TYPE_CHECKING:  # built from the option table at import: to mypy, models of Any fields

    class _OptionTableModel(BaseModel):
        def __getattr__(self, name: str) -> Any: ...

    class PlanOptionsModel(_OptionTableModel): ...

    class JobOptionsModel(_OptionTableModel): ...

else:
    PlanOptionsModel = options_model(
        "PlanOptionsModel",
        """The options of ``planner.plan.PlanOptions`` (built from its table,
    ``planner.options.option_specs``) but ``pool_size``: same names, defaults and choices, the
    service's maximum where it has its own (``SERVICE_MAXIMA``). ``time_budget`` is also
    bounded by the setting ``MAX_PLAN_SECONDS``, ``candidates`` by ``MAX_PLAN_CANDIDATES``.""",
        leave_out=JOB_ONLY_OPTIONS,
    )


if not TYPE_CHECKING:
    JobOptionsModel = options_model(
        "JobOptionsModel",
        """The options of a job item, as ``planner.batch`` items take them: those of
    ``planner.plan.PlanOptions`` but ``seed``, which is the item's own field (built from the
    table, ``planner.options.option_specs``; ``pool_size`` at most ``MAX_JOB_POOL_SIZE``).""",
        leave_out=("seed",),
    )
