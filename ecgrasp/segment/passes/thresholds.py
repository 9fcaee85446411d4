"""A pass's thresholds as its algorithm's keywords: every field of its frozen ``Params``
carries the name of the keyword it sets, so a new threshold is one field (with its default
and its line in ``meanings``) and nothing more."""

from __future__ import annotations

import dataclasses
from typing import Any


def thresholds(params: Any) -> dict[str, Any]:
    """{field name: value} of every field of the frozen dataclass ``params`` (its class
    attributes, ``name`` and ``meanings``, are no fields)."""
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
