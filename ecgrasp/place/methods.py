"""The placement methods, by name: ours (``ellipse``) and the baselines, a registry.

Each method maps a :class:`~ecgrasp.place.search.StageContext` to a
:class:`~ecgrasp.place.search.Proposal` (or None): ours builds the elliptical-cone fields of the
stage and takes their minimum (:func:`~ecgrasp.place.search.search_field_minimum`); the
baselines are in :mod:`ecgrasp.place.baselines`. A new method is one function and one entry in
:data:`METHODS`.
"""

from __future__ import annotations

from collections.abc import Callable

from ecgrasp.field.potential import ObjectField, build_fields
from ecgrasp.place import baselines
from ecgrasp.place.search import Proposal, StageContext, search_field_minimum


def ellipse_fields(ctx: StageContext) -> list[ObjectField]:
    """Our fields at this stage: attractive on El_g, repulsive on every other El."""
    s = ctx.scene
    return build_fields(
        int(s.ids[ctx.grasped]),
        s.ellipses[ctx.grasped],
        ctx.d_cg_m,
        [int(s.ids[i]) for i in ctx.others],
        [s.ellipses[i] for i in ctx.others],
        [float(s.heights_m[i]) for i in ctx.others],
        params=ctx.params.field,
    )


def propose_ellipse(ctx: StageContext) -> Proposal | None:
    """Ours: minimum of the elliptical-cone resultant field, refined continuously."""
    return search_field_minimum(ellipse_fields(ctx), ctx)


#: method name -> its proposal function (``PlannerParams.method`` picks one)
METHODS: dict[str, Callable[[StageContext], Proposal | None]] = {
    "ellipse": propose_ellipse,
    "rect-apf": baselines.propose_rect_apf,
    "rsc": baselines.propose_rsc,
    "circle": baselines.propose_circle,
}


def method(name: str) -> Callable[[StageContext], Proposal | None]:
    """The proposal function of the method ``name`` (one of :data:`METHODS`)."""
    return METHODS[name]
