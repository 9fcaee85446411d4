"""Every pass's own thresholds as settings: the fields of its ``Params`` that have a default
(the configuration's flat ``[segment]`` keys set the others), by the pass's name, each with
its one line of meaning (``Params.meanings``).

In a configuration file they are ``[segment.<pass>]`` tables (``[segment.touching]``
``crease_m = 0.004``); ``ecgrasp config`` lists them all with their values and sources, and
:class:`ecgrasp.segment.params.SegmentParams` carries the ones set (``tuning``) to
:mod:`ecgrasp.segment.pass_order` and the board's rules, which build each pass's ``Params``
with them."""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import typing
from dataclasses import dataclass
from typing import Any

#: the pass modules under ``segment/passes/`` whose ``Params`` hold thresholds of their own
PASS_MODULES = (
    "merge_overlapping",
    "split_bridged",
    "merge_rims",
    "merge_fragments",
    "merge_occluded",
    "split_touching",
    "split_stacked",
    "find_sparse",
    "find_dark",
    "find_coloured",
    "find_flat",
    "reject_short",
    "reject_noise",
    "reject_small",
    "reject_low",
    "reject_smear",
    "reject_table_edge",
    "reject_below",
    "reject_hanging",
    "reject_beyond",
    "reject_rim",
)


@dataclass(frozen=True)
class Knob:
    """One threshold of one pass: ``[segment.<table>] <key>``."""

    table: str
    key: str
    default: Any
    annotation: Any
    meaning: str
    #: whether it must be above zero (a cell, a window, a stride: ``Params.positive``)
    positive: bool = False


@functools.cache
def knobs() -> tuple[Knob, ...]:
    """Every pass's own thresholds, in the passes' order, then their fields' order."""
    out = []
    for module in PASS_MODULES:
        params = importlib.import_module(f"ecgrasp.segment.passes.{module}").Params
        hints = typing.get_type_hints(params)
        meanings = getattr(params, "meanings", {})
        positive = getattr(params, "positive", frozenset())
        for f in dataclasses.fields(params):
            if f.default is dataclasses.MISSING:
                continue  # set from the flat [segment] keys
            meaning = meanings.get(f.name, "")
            out.append(
                Knob(params.name, f.name, f.default, hints[f.name], meaning, f.name in positive)
            )
    return tuple(out)


def pass_names() -> tuple[str, ...]:
    """The name of every pass in :data:`PASS_MODULES` (its ``Params.name``)."""
    return tuple(
        importlib.import_module(f"ecgrasp.segment.passes.{m}").Params.name for m in PASS_MODULES
    )


def check_tuning(tuning: tuple[tuple[str, str, Any], ...]) -> None:
    """Raise ValueError unless every ``(pass name, key, value)`` of ``tuning`` names a
    threshold of :func:`knobs` with a value it can take: numbers finite and not negative
    (thresholds are sizes, shares, counts and margins), above zero for the ones a pass divides
    by or steps with (``Knob.positive``), a range's low end not above its high end."""
    known = {(k.table, k.key): k for k in knobs()}
    for name, key, value in tuning:
        if (name, key) not in known:
            raise ValueError(f"segment.{name}.{key} is not a threshold of a segmentation pass")
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if isinstance(v, bool):
                continue
            if not math.isfinite(float(v)) or v < 0:
                raise ValueError(f"segment.{name}.{key} must be a finite number >= 0, got {v!r}")
            if v == 0 and known[(name, key)].positive:
                raise ValueError(f"segment.{name}.{key} must be above 0, got {v!r}")
        if isinstance(value, tuple) and len(value) == 2 and value[0] > value[1]:
            raise ValueError(f"segment.{name}.{key}: its low end {value[0]} is above {value[1]}")


def tuned(step: Any, tuning: tuple[tuple[str, str, Any], ...]) -> Any:
    """The pass ``step`` (a frozen ``Params``) with the thresholds ``tuning`` sets for it
    (``(pass name, key, value)`` triples; the others keep theirs)."""
    mine = {key: value for name, key, value in tuning if name == step.name}
    return dataclasses.replace(step, **mine) if mine else step
