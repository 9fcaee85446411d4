"""Elliptical-cone potential fields (BRIEF.md stage 4): pure, closed form, vectorised.

- :mod:`ecgrasp.field.ellipse`: the :class:`Ellipse` footprint record, ρ(p) and support functions;
- :mod:`ecgrasp.field.potential`: attractive, repulsive and resultant fields at points and on grids.
"""

from ecgrasp.field.ellipse import Ellipse
from ecgrasp.field.potential import FieldParams, Grid, ObjectField

__all__ = ["Ellipse", "FieldParams", "Grid", "ObjectField"]
