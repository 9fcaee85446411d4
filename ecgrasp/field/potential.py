"""Attractive, repulsive and resultant elliptical-cone fields (our equations for the paper's lost
eqs. 5-10; docs/method.md gives the reasons).

With q(p) = ρ(p)² the squared elliptical cone of an object's ellipse El (see
:mod:`ecgrasp.field.ellipse`) and s(p) = max(q(p) − 1, 0) (zero inside El):

- attractive field of the current grasped object g::

      F_at(p) = μ · (a_g / d_cg)² · (√(1 + s_g(p)²) − 1)

  0 inside El_g, then increasing, with a zero slope on El_g (C¹: no kink where the object's old
  footprint ends, so its minimum is well posed); far out it behaves like μ·(x/d_cg)² with x the
  displacement along the major axis and μ·(x·a_g/(b_g·d_cg))² along the minor one (the classic
  quadratic attractive potential, measured in units of d_cg, the distance from g to its nearest
  object; never cheaper than that in any direction);
- repulsive field of every other object r (target included)::

      F_rep(p) = k_rep · (h_r / h_ref) · κ² / (κ² + s_r(p))

  equal to k_rep·h_r/h_ref inside El_r, then decreasing to 0, stronger for taller objects;
- resultant field F_res = F_at + Σ_r F_rep (the paper's eq. 9).

Both are functions of ρ only (level sets are the scaled copies of El: same-eccentricity
equivalence), continuous everywhere (s is continuous and 0 on El) and constant inside El; along
the minor axis ρ grows a/b times faster per metre than along the major axis, so each field
changes at different rates along the two axes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ecgrasp.field.ellipse import Ellipse


@dataclass(frozen=True)
class FieldParams:
    """Parameters of the fields (defaults and reasons in docs/method.md).

    Attributes
    ----------
    mu : float
        μ, weight of the attractive field (dimensionless, > 0).
    k_rep : float
        Weight of the repulsive fields (dimensionless, > 0).
    kappa : float
        κ, reach of a repulsive field in units of ρ²: it halves at ρ² = 1 + κ².
    h_ref_m : float
        Reference height: an object of this height repels with strength k_rep.
    d_cg_min_m : float
        Floor on d_cg (objects touching or overlapping would otherwise make it 0).
    """

    mu: float = 1.0
    k_rep: float = 1.0
    kappa: float = 1.0
    h_ref_m: float = 0.1
    d_cg_min_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("mu", "k_rep", "kappa", "h_ref_m", "d_cg_min_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"field parameter {name} must be finite and > 0, got {v}")


@dataclass(frozen=True)
class ObjectField:
    """One object's field: ``kind`` 'attractive' (coefficient = μ(a/d_cg)²) or 'repulsive'
    (coefficient = k_rep·h/h_ref, the value inside El), built on ``ellipse``; ``kappa`` is κ
    (repulsive only)."""

    object_id: int
    kind: str
    ellipse: Ellipse
    coefficient: float
    kappa: float = 1.0


def excess(rho_sq: np.ndarray) -> np.ndarray:
    """s = max(ρ² − 1, 0): 0 inside El, continuous across its boundary."""
    return np.maximum(np.asarray(rho_sq) - 1.0, 0.0)


def attractive_value(rho_sq: np.ndarray, *, coefficient: float) -> np.ndarray:
    """F_at = coefficient · (√(1 + s²) − 1), s = max(ρ² − 1, 0)."""
    s = excess(rho_sq)
    return coefficient * (np.sqrt(1.0 + s * s) - 1.0)


def attractive_rho_sq_bound(value: float, *, coefficient: float) -> float:
    """The largest ρ² where F_at ≤ ``value`` (inverse of :func:`attractive_value`)."""
    r = 1.0 + max(float(value), 0.0) / coefficient
    return 1.0 + float(np.sqrt(r * r - 1.0))


def repulsive_value(rho_sq: np.ndarray, *, coefficient: float, kappa: float) -> np.ndarray:
    """F_rep = coefficient · κ² / (κ² + max(ρ² − 1, 0))."""
    k2 = kappa * kappa
    return coefficient * k2 / (k2 + excess(rho_sq))


def attractive_coefficient(ellipse: Ellipse, d_cg_m: float, params: FieldParams) -> float:
    """μ · (a / d_cg)², with d_cg floored at ``params.d_cg_min_m``.

    With a (not b) the far field costs μ·(x/d_cg)² along the major axis, its cheapest direction,
    and more along the minor one: an elongated object is never sent far along its length.
    """
    d = max(float(d_cg_m), params.d_cg_min_m)
    return params.mu * (ellipse.a / d) ** 2


def repulsive_coefficient(height_m: float, params: FieldParams) -> float:
    """k_rep · h / h_ref (taller objects repel more); negative heights count as 0."""
    return params.k_rep * max(float(height_m), 0.0) / params.h_ref_m


def build_fields(
    grasped_id: int,
    grasped: Ellipse,
    d_cg_m: float,
    other_ids: Sequence[int],
    others: Sequence[Ellipse],
    other_heights_m: Sequence[float],
    *,
    params: FieldParams = FieldParams(),
) -> list[ObjectField]:
    """The attractive field of the grasped object followed by the repulsive field of every other."""
    fields = [
        ObjectField(
            int(grasped_id),
            "attractive",
            grasped,
            attractive_coefficient(grasped, d_cg_m, params),
            params.kappa,
        )
    ]
    for oid, e, h in zip(other_ids, others, other_heights_m, strict=True):
        fields.append(
            ObjectField(int(oid), "repulsive", e, repulsive_coefficient(h, params), params.kappa)
        )
    return fields


def field_at(field: ObjectField, points_m: np.ndarray) -> np.ndarray:
    """One object's field at (..., 2) table points (closed form); shape (...), float64."""
    rho_sq = field.ellipse.rho(points_m) ** 2
    if field.kind == "attractive":
        return attractive_value(rho_sq, coefficient=field.coefficient)
    return repulsive_value(rho_sq, coefficient=field.coefficient, kappa=field.kappa)


def resultant_at(fields: Sequence[ObjectField], points_m: np.ndarray) -> np.ndarray:
    """F_res at (..., 2) table points; shape (...), float64."""
    pts = np.asarray(points_m, dtype=np.float64)
    out = np.zeros(pts.shape[:-1])
    for f in fields:
        out += field_at(f, pts)
    return out


@dataclass(frozen=True)
class Grid:
    """A regular grid of cell centres over a table rectangle.

    Cell (iy, ix) has centre (x0 + ix·resolution_m, y0 + iy·resolution_m); arrays on the grid
    have shape (ny, nx) (row = y).
    """

    x0: float
    y0: float
    resolution_m: float
    nx: int
    ny: int

    @classmethod
    def over(cls, workspace_table_m: Sequence[float], resolution_m: float) -> Grid:
        """Cell centres covering [xmin, xmax] × [ymin, ymax] at ``resolution_m``."""
        xmin, ymin, xmax, ymax = (float(v) for v in workspace_table_m)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(
                f"workspace must have xmax > xmin and ymax > ymin, got {workspace_table_m}"
            )
        if not (np.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution must be > 0, got {resolution_m}")
        nx = max(1, int(np.ceil((xmax - xmin) / resolution_m - 1e-9)))
        ny = max(1, int(np.ceil((ymax - ymin) / resolution_m - 1e-9)))
        # Centre the cells in the rectangle.
        x0 = xmin + 0.5 * ((xmax - xmin) - (nx - 1) * resolution_m)
        y0 = ymin + 0.5 * ((ymax - ymin) - (ny - 1) * resolution_m)
        return cls(x0, y0, float(resolution_m), nx, ny)

    @property
    def xs(self) -> np.ndarray:
        """(nx,) float64 cell-centre x."""
        return self.x0 + self.resolution_m * np.arange(self.nx)

    @property
    def ys(self) -> np.ndarray:
        """(ny,) float64 cell-centre y."""
        return self.y0 + self.resolution_m * np.arange(self.ny)

    def point(self, iy: int, ix: int) -> np.ndarray:
        return np.array([self.x0 + ix * self.resolution_m, self.y0 + iy * self.resolution_m])

    def to_dict(self) -> dict:
        return {
            "x0_m": self.x0,
            "y0_m": self.y0,
            "resolution_m": self.resolution_m,
            "nx": self.nx,
            "ny": self.ny,
        }


def _rho_sq_plus(
    ellipse: Ellipse, xs: np.ndarray, ys: np.ndarray, offset: float, dtype: np.dtype
) -> np.ndarray:
    """(ny, nx) array of ρ² + offset, built separably: A dx² + 2B dx dy + C dy² (+ offset)."""
    M = ellipse.quadratic_form()
    dx = (xs - ellipse.center_m[0]).astype(dtype)
    dy = (ys - ellipse.center_m[1]).astype(dtype)
    out = np.multiply.outer(dy, (2.0 * M[0, 1]) * dx)
    out += (M[0, 0] * dx * dx + offset).astype(dtype)[None, :]
    out += (M[1, 1] * dy * dy).astype(dtype)[:, None]
    return out


def field_on_grid(
    field: ObjectField, grid: Grid, *, dtype: np.dtype = np.float32, out: np.ndarray | None = None
) -> np.ndarray:
    """One object's field on ``grid``: (ny, nx) array of ``dtype``; added into ``out`` if given."""
    return _fields_on(field, grid.xs, grid.ys, dtype=dtype, out=out)


def _fields_on(
    field: ObjectField,
    xs: np.ndarray,
    ys: np.ndarray,
    *,
    dtype: np.dtype = np.float32,
    out: np.ndarray | None = None,
) -> np.ndarray:
    if field.kind == "attractive":
        t = _rho_sq_plus(field.ellipse, xs, ys, -1.0, dtype)
        np.maximum(t, 0.0, out=t)
        np.multiply(t, t, out=t)
        t += 1.0
        np.sqrt(t, out=t)
        t -= 1.0
        t *= field.coefficient
    else:
        k2 = field.kappa * field.kappa
        # κ²/(κ² + max(ρ² − 1, 0)) = κ² / max(ρ² − 1 + κ², κ²)
        t = _rho_sq_plus(field.ellipse, xs, ys, k2 - 1.0, dtype)
        np.maximum(t, k2, out=t)
        np.divide(field.coefficient * k2, t, out=t)
    if out is None:
        return t
    out += t
    return out


def resultant_on_axes(
    fields: Sequence[ObjectField], xs: np.ndarray, ys: np.ndarray, *, dtype=np.float32
) -> np.ndarray:
    """F_res on the tensor grid ys × xs: (len(ys), len(xs)) array of ``dtype``."""
    if len(fields) * len(xs) * len(ys) <= 20_000:
        return _resultant_small(fields, xs, ys).astype(dtype, copy=False)
    out = np.zeros((len(ys), len(xs)), dtype=dtype)
    for f in fields:
        _fields_on(f, xs, ys, dtype=dtype, out=out)
    return out


def _resultant_small(fields: Sequence[ObjectField], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Every field at once on a small grid, float64 (fewer numpy calls than one per field)."""
    out = np.zeros((len(ys), len(xs)))
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    for kind in ("attractive", "repulsive"):
        fs = [f for f in fields if f.kind == kind]
        if not fs:
            continue
        M = np.array([f.ellipse.quadratic_form()[[0, 0, 1], [0, 1, 1]] for f in fs])  # (J, 3)
        c = np.array([f.ellipse.center_m for f in fs])
        dx = xs[None, :] - c[:, :1]  # (J, C)
        dy = ys[None, :] - c[:, 1:]  # (J, R)
        t = (2 * M[:, 1:2] * dy)[:, :, None] * dx[:, None, :]
        t += (M[:, 0:1] * dx * dx)[:, None, :]
        t += (M[:, 2:3] * dy * dy)[:, :, None]
        coef = np.array([f.coefficient for f in fs])[:, None, None]
        if kind == "attractive":
            e = np.maximum(t - 1.0, 0.0)
            out += np.sum(coef * (np.sqrt(1.0 + e * e) - 1.0), axis=0)
        else:
            k2 = np.array([f.kappa**2 for f in fs])[:, None, None]
            out += np.sum(coef * k2 / (k2 + np.maximum(t - 1.0, 0.0)), axis=0)
    return out


def resultant_on_grid(fields: Sequence[ObjectField], grid: Grid, *, dtype=np.float32) -> np.ndarray:
    """F_res on ``grid``: (ny, nx) array of ``dtype`` (float32 by default, for speed)."""
    return resultant_on_axes(fields, grid.xs, grid.ys, dtype=dtype)
